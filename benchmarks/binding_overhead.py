#!/usr/bin/env python3
"""binding_overhead.py: what calling kinojgm from Python costs over calling it from C++.

The same computations on the same inputs (python/tests/reference.cpp and
python/tests/scenario.py): one KinoJss search on a known 20 x 20 m forest of 40
trunks (work-bounded, so both do the same expansions), and one Mpc real-time
iteration (N = 20, hover reference, 50 steps per repetition, warm-started as in a
control loop). The C++ side is kinojgm_py_reference --bench R; the rounds alternate
C++ and Python in one run so that both see the same machine load.

    PYTHONPATH=build/python python3 benchmarks/binding_overhead.py \\
        --reference build/python/kinojgm_py_reference [--repeats 10] [--rounds 20]

Prints medians over all repetitions of all rounds (an MPC sample is the mean of 50
steps) and the ratios Python / C++. Many short rounds, so that load changes on a
shared machine hit both sides alike. Two Python-only rows split the call overhead:
the same search 200 times back to back (warm caches) and the cheapest pybind11 call that creates an object
(kinojgm.SearchParams()) right after the MPC steps, as the search is called.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "python", "tests"))
import scenario  # noqa: E402

import kinojgm  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--reference", default=os.path.join("build", "python", "kinojgm_py_reference"),
                    help="the C++ side (default build/python/kinojgm_py_reference)")
parser.add_argument("--repeats", type=int, default=10, help="repetitions per round (default 10)")
parser.add_argument("--rounds", type=int, default=20, help="alternating C++ / Python rounds (default 20)")
args = parser.parse_args()

world = scenario.world()
vmap = scenario.known_map(world)
jss = kinojgm.KinoJss(vmap, scenario.search_params())
first = jss.search(scenario.START, goal=scenario.GOAL, disturbance=scenario.WIND)
first.raise_for_status()
mpc = kinojgm.Mpc()
ref = scenario.hover_reference(mpc.horizon)
x0 = scenario.mpc_start()
zero = [0.0, 0.0, 0.0]

cpp = {"search": [], "search_internal": [], "step": []}
py = {"search": [], "search_internal": [], "step": [], "step_u0": [], "cold_object": []}
for _ in range(args.rounds):
    out = json.loads(subprocess.run([args.reference, "--bench", str(args.repeats)], check=True,
                                    capture_output=True, text=True).stdout)["bench"]
    cpp["search"] += out["kino_jss_search_samples_s"]
    cpp["search_internal"] += out["kino_jss_internal_samples_s"]
    cpp["step"] += out["mpc_step_samples_s"]
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        r = jss.search(scenario.START, goal=scenario.GOAL, disturbance=scenario.WIND)
        py["search"].append(time.perf_counter() - t0)
        py["search_internal"].append(r.stats["time_s"])
        assert r.ok and r.stats["expanded"] == first.stats["expanded"]
        for key, call in (("step", mpc.step), ("step_u0", mpc.step_u0)):
            mpc.reset()
            mpc.set_reference(ref)
            t0 = time.perf_counter()
            for _ in range(50):
                call(x0, zero)
            py[key].append((time.perf_counter() - t0) / 50)
        t0 = time.perf_counter()
        kinojgm.SearchParams()
        py["cold_object"].append(time.perf_counter() - t0)
warm_call = []
for _ in range(200):
    t0 = time.perf_counter()
    r = jss.search(scenario.START, goal=scenario.GOAL, disturbance=scenario.WIND)
    warm_call.append(time.perf_counter() - t0 - r.stats["time_s"])

c_search, c_step = statistics.median(cpp["search"]), statistics.median(cpp["step"])
# The search times itself (SearchStats.time_s): wall time of the call minus that is
# the cost of the call itself, measured in the same process.
c_call = statistics.median([w - i for w, i in zip(cpp["search"], cpp["search_internal"])])
p_call = statistics.median([w - i for w, i in zip(py["search"], py["search_internal"])])
c_int, p_int = statistics.median(cpp["search_internal"]), statistics.median(py["search_internal"])
p_search, p_step, p_u0 = (statistics.median(py[k]) for k in ("search", "step", "step_u0"))
print(f"load average at start of the report: {os.getloadavg()}")
print("| call | C++ median | Python median | Python - C++ | ratio |")
print("| --- | --- | --- | --- | --- |")
print(f"| KinoJss search ({first.stats['expanded']} expansions) | {1e3 * c_search:.3f} ms | {1e3 * p_search:.3f} ms "
      f"| {1e6 * (p_search - c_search):+.1f} us | {p_search / c_search:.3f} |")
print(f"| KinoJss search, its own timer (SearchStats.time_s) | {1e3 * c_int:.3f} ms | {1e3 * p_int:.3f} ms "
      f"| {1e6 * (p_int - c_int):+.1f} us | {p_int / c_int:.3f} |")
print(f"| KinoJss search, call minus its own timer | {1e6 * c_call:.1f} us | {1e6 * p_call:.1f} us "
      f"| {1e6 * (p_call - c_call):+.1f} us | |")
print(f"| Mpc.step (N = {mpc.horizon}, dict of arrays) | {1e6 * c_step:.1f} us | {1e6 * p_step:.1f} us "
      f"| {1e6 * (p_step - c_step):+.1f} us | {p_step / c_step:.3f} |")
print(f"| Mpc.step_u0 (N = {mpc.horizon}, u0 only) | {1e6 * c_step:.1f} us | {1e6 * p_u0:.1f} us "
      f"| {1e6 * (p_u0 - c_step):+.1f} us | {p_u0 / c_step:.3f} |")
print(f"| KinoJss search call minus its own timer, back to back (Python only) | | "
      f"{1e6 * statistics.median(warm_call):.1f} us | | |")
print(f"| SearchParams() after the MPC steps: a cold pybind11 call (Python only) | | "
      f"{1e6 * statistics.median(py['cold_object']):.1f} us | | |")
