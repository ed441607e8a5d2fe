#!/usr/bin/env bash
# The Table II benchmark end to end, small (ctest table2_closed_loop_smoke): 2 seeds per
# case and method at 149 trunks and a 20 s limit, flown once unsharded and once as two
# shards merged; checks the JSON lines' and the aggregate's schema and that the merge of
# the shards equals the unsharded run.
#
#   table2_smoke.sh TABLE2_BINARY WORK_DIR
set -euo pipefail
bin=$1
dir=$2
rm -rf "$dir"
mkdir -p "$dir"
args=(--seeds 1..2 --obstacles 149 --time-limit 20)
"$bin" "${args[@]}" --out-dir "$dir/whole" > /dev/null
"$bin" "${args[@]}" --shard 0/2 --out-dir "$dir/sharded" > /dev/null
"$bin" "${args[@]}" --shard 1/2 --out-dir "$dir/sharded" > /dev/null
"$bin" --merge "$dir/sharded/flights-0of2.jsonl" "$dir/sharded/flights-1of2.jsonl" --out-dir "$dir/sharded" > /dev/null
python3 - "$dir" <<'PY'
import json, sys
d = sys.argv[1]
lines = [json.loads(l) for l in open(d + "/whole/flights-0of1.jsonl")]
assert len(lines) == 12, f"expected 12 flights, got {len(lines)}"
need = {"case", "method", "seed", "success", "reason", "flight_time", "error_mean", "error_max", "min_clearance",
        "replans", "failed_replans", "step_p50", "step_p99"}
for l in lines:
    missing = need - set(l)
    assert not missing, f"flight line lacks {missing}: {l}"
agg = json.load(open(d + "/whole/aggregate.json"))
for case in ("0,2,0", "-1,2,0"):
    for m in ("kinojgm", "wu2021", "zhou_gpmpc"):
        a = agg[case][m]
        for k in ("flights", "successes", "success_rate", "success_wilson95", "time", "error_mean", "paired_vs_kinojgm"):
            assert k in a, f"aggregate {case}/{m} lacks {k}"
        assert a["flights"] == 2
        assert sum(1 for l in lines if l["case"] == case and l["method"] == m and l["min_clearance"] <= 0.25 and l["success"]) == 0
sharded = json.load(open(d + "/sharded/aggregate.json"))
assert sharded == agg, "the merge of two shards differs from the unsharded run"
print("table2 smoke: schema ok, shards merge to the unsharded aggregate")
PY
