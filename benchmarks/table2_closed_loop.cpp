// table2_closed_loop: the paper's Table II, KinoJGM against its two baselines in closed
// loop, one command, shardable for batch schedulers.
//
// Scenario (DESIGN.md's Table II, docs/BENCHMARKS.md): a 40 x 40 x 5 m forest of
// --obstacles trunks (249 by default), start (-17, -17, 1.5) and goal (17, 17, 1.5) m
// (48 m apart, opposite corners), the map unknown and sensed by the 80 x 60 depth camera,
// the disturbance n_f of each case plus the paper's Gaussian noise bounded at 0.5 m/s^2
// (sim/Wind), the drag-afflicted Plant, the estimator's state (not the true state), the
// design's 60 s limit. Cases: n_f = [0, 2, 0] and [-1, 2, 0] m/s^2. Methods, the three
// presets (configs/*.yaml): kinojgm (Kino-JSS with e_f + local planner + corridors +
// GP-MPC), wu2021 (Kino-RS + NMPC, both given e_f), zhou_gpmpc (Kino-RS + GP-MPC, no
// disturbance awareness). The same seeds for all three.
//
// Metrics per flight: success (goal within 0.5 m, no collision, within 60 s), flight
// time, error (two: `error_mean`, the mean distance between the vehicle and the
// reference it tracks; `error_max`, the largest such distance, i.e. the largest
// deviation from the committed route at the current time), minimum clearance, replans
// and their failures, compute time per control step (p50 / p99).
//
//   table2_closed_loop [--seeds A..B] [--obstacles N] [--shard I/N] [--out-dir DIR]
//                      [--merge FILE...] [--time-limit S] [--methods M,...] [--pictures SEED]
//
// Each flight appends one JSON line to DIR/flights-<I>of<N>.jsonl as soon as it lands
// (so Ctrl-C keeps every finished flight); the flights are enumerated (case, method,
// seed) and shard I of N flies those with index % N == I. Without --merge the run ends
// by aggregating its own lines; `--merge FILE...` aggregates the lines of all shards
// instead (no flight): DIR/aggregate.json (per case and method: success with a Wilson
// 95 % interval, time and error mean / median / std over successes, paired ratios
// against KinoJGM on the flights both succeed) and DIR/table.md (the paper's shape, the
// paper's figures beside).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

#include "kinojgm/kinojgm.hpp"
#include "kinojgm_cli.hpp"

namespace {

using namespace kinojgm;
using nlohmann::json;

std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

struct Case {
  const char* name;
  Vec3 n_f;
};
const Case kCases[] = {{"0,2,0", Vec3(0.0, 2.0, 0.0)}, {"-1,2,0", Vec3(-1.0, 2.0, 0.0)}};
const char* const kMethods[] = {"kinojgm", "wu2021", "zhou_gpmpc"};

PipelineOptions preset(const std::string& m) {
  return m == "wu2021" ? wu2021Preset() : m == "zhou_gpmpc" ? zhouGpMpcPreset() : kinojgmPreset();
}

/// The paper's Table II (success %, time s, error m) for the table's last columns.
struct Paper {
  double success, time, error;
};
Paper paperFigure(const std::string& c, const std::string& m) {
  if (c == "0,2,0") return m == "wu2021" ? Paper{90, 9.98, 5.17} : m == "zhou_gpmpc" ? Paper{80, 13.61, 4.1} : Paper{90, 7.32, 1.60};
  return m == "wu2021" ? Paper{75, 14.3, 6.11} : m == "zhou_gpmpc" ? Paper{70, 13.8, 5.33} : Paper{80, 9.76, 2.19};
}

json flightLine(const std::string& c, const std::string& m, std::uint64_t seed, const Result<FlightResult>& r) {
  json j;
  j["case"] = c;
  j["method"] = m;
  j["seed"] = seed;
  if (!r) {
    j["success"] = false;
    j["reason"] = "error: " + r.message();
    return j;
  }
  j["success"] = r->success;
  j["reason"] = r->reason;
  j["flight_time"] = r->flight_time;
  j["error_mean"] = r->error_mean;
  j["error_max"] = r->error_max;
  j["min_clearance"] = r->min_clearance;
  j["collision_steps"] = r->collision_steps;
  j["replans"] = r->replans;
  j["failed_replans"] = r->failed_replans;
  j["replan_failures"] = r->replan_failures;
  j["emergency_brakes"] = r->emergency_brakes;
  j["escapes"] = r->escapes;
  j["rescues"] = r->rescues;
  j["step_p50"] = r->step.p50;
  j["step_p99"] = r->step.p99;
  j["step_cpu_p50"] = r->step_cpu.p50;
  j["step_cpu_p99"] = r->step_cpu.p99;
  j["mean_speed"] = r->mean_speed;
  return j;
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
double mean(const std::vector<double>& v) {
  if (v.empty()) return NAN;
  double s = 0;
  for (double x : v) s += x;
  return s / v.size();
}
double stddev(const std::vector<double>& v) {
  if (v.size() < 2) return NAN;
  const double m = mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / (v.size() - 1));
}
/// Wilson score interval, 95 %.
std::pair<double, double> wilson(int k, int n) {
  if (n == 0) return {NAN, NAN};
  const double z = 1.959963984540054, p = static_cast<double>(k) / n;
  const double d = 1 + z * z / n, c = (p + z * z / (2.0 * n)) / d;
  const double h = z * std::sqrt(p * (1 - p) / n + z * z / (4.0 * n * n)) / d;
  return {std::max(0.0, c - h), std::min(1.0, c + h)};
}
json num(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

/// Aggregates JSON lines into aggregate.json and table.md under dir.
int aggregate(const std::vector<json>& lines, const std::string& dir) {
  // Deduplicate by (case, method, seed): a merge of overlapping shards counts a flight once.
  std::map<std::tuple<std::string, std::string, std::uint64_t>, json> flights;
  for (const json& j : lines) flights[{j.at("case"), j.at("method"), j.at("seed").get<std::uint64_t>()}] = j;
  json agg = json::object();
  std::string md = "| disturbance [m/s^2] | method | success (Wilson 95 %) | time [s] mean / median | error_mean [m] "
                   "mean / median | error_max [m] median | time / KinoJGM (paired) | paper: success, time, error |\n"
                   "| --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const Case& c : kCases) {
    // KinoJGM's successes by seed, for the paired ratios.
    std::map<std::uint64_t, json> ref;
    for (const auto& [key, j] : flights)
      if (std::get<0>(key) == c.name && std::get<1>(key) == "kinojgm" && j.value("success", false)) ref[std::get<2>(key)] = j;
    for (const char* m : kMethods) {
      int n = 0, k = 0;
      std::vector<double> t, e, emax, ratio_t, ratio_e;
      std::map<std::string, int> reasons;
      for (const auto& [key, j] : flights) {
        if (std::get<0>(key) != c.name || std::get<1>(key) != m) continue;
        ++n;
        ++reasons[j.value("reason", std::string("?"))];
        if (!j.value("success", false)) continue;
        ++k;
        t.push_back(j.at("flight_time"));
        e.push_back(j.at("error_mean"));
        emax.push_back(j.at("error_max"));
        const auto r = ref.find(std::get<2>(key));
        if (r != ref.end()) {
          ratio_t.push_back(j.at("flight_time").get<double>() / r->second.at("flight_time").get<double>());
          ratio_e.push_back(j.at("error_mean").get<double>() / r->second.at("error_mean").get<double>());
        }
      }
      if (n == 0) continue;
      const auto [lo, hi] = wilson(k, n);
      json a;
      a["flights"] = n;
      a["successes"] = k;
      a["success_rate"] = static_cast<double>(k) / n;
      a["success_wilson95"] = {num(lo), num(hi)};
      a["time"] = {{"mean", num(mean(t))}, {"median", num(median(t))}, {"std", num(stddev(t))}};
      a["error_mean"] = {{"mean", num(mean(e))}, {"median", num(median(e))}, {"std", num(stddev(e))}};
      a["error_max"] = {{"mean", num(mean(emax))}, {"median", num(median(emax))}, {"std", num(stddev(emax))}};
      a["paired_vs_kinojgm"] = {{"pairs", ratio_t.size()}, {"time_ratio_median", num(median(ratio_t))},
                                {"error_ratio_median", num(median(ratio_e))}};
      a["outcomes"] = reasons;
      agg[std::string(c.name)][m] = a;
      const Paper p = paperFigure(c.name, m);
      auto f = [](double x, const char* fmt) {
        if (!std::isfinite(x)) return std::string("-");
        char b[32];
        std::snprintf(b, sizeof b, fmt, x);
        return std::string(b);
      };
      const std::string paired = ratio_t.empty() || std::string(m) == "kinojgm"
                                     ? std::string("-")
                                     : f(median(ratio_t), "%.2fx") + " (" + std::to_string(ratio_t.size()) + " pairs)";
      char row[640];
      std::snprintf(row, sizeof row, "| [%s] | %s | %d / %d = %.0f %% (%.0f-%.0f %%) | %s / %s | %s / %s | %s | %s | %.0f %%, %.2f, %.2f |\n",
                    c.name, m, k, n, 100.0 * k / n, 100 * lo, 100 * hi, f(mean(t), "%.2f").c_str(),
                    f(median(t), "%.2f").c_str(), f(mean(e), "%.3f").c_str(), f(median(e), "%.3f").c_str(),
                    f(median(emax), "%.3f").c_str(), paired.c_str(), p.success, p.time, p.error);
      md += row;
    }
  }
  std::ofstream(dir + "/aggregate.json") << agg.dump(2) << "\n";
  std::ofstream(dir + "/table.md") << md;
  std::cout << md;
  return 0;
}

std::vector<json> readLines(const std::vector<std::string>& files, bool* ok) {
  std::vector<json> out;
  *ok = true;
  for (const std::string& f : files) {
    std::ifstream in(f);
    if (!in) {
      std::cerr << "table2_closed_loop: cannot read " << f << "\n";
      *ok = false;
      continue;
    }
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      if (line.empty()) continue;
      json j = json::parse(line, nullptr, false);
      if (j.is_discarded() || !j.contains("case") || !j.contains("method") || !j.contains("seed")) {
        std::cerr << "table2_closed_loop: " << f << ":" << n << ": not a flight line\n";
        *ok = false;
        continue;
      }
      out.push_back(std::move(j));
    }
  }
  return out;
}

/// The pictures of one flight: top view (Fig. 7), time series (Fig. 8), viewer page.
void writePictures(const FlightResult& r, const std::string& out_dir, const std::string& case_name, const char* method,
                   std::uint64_t seed) {
  std::string tag = case_name + "_" + method;
  std::replace(tag.begin(), tag.end(), ',', '_');
  const std::string dir = out_dir + "/pictures";
  ::mkdir(dir.c_str(), 0755);
  const std::string sub = dir + "/" + tag;
  ::mkdir(sub.c_str(), 0755);
  FlightRecord record = r.record;
  record.name = std::string(method) + ", seed " + std::to_string(seed) + ", n_f = [" + case_name + "] m/s^2: " +
                r.reason + (r.success ? "" : " (failed)");
  auto report = [](const Check& c) {
    if (!c) std::cerr << "table2_closed_loop: pictures: " << c.message() << "\n";
  };
  report(writeFlightTopViewSvg(record, sub + "/top.svg"));
  FlightTimeSeriesOptions ts;
  ts.title = record.name;
  report(writeFlightTimeSeriesSvg(r.log, sub + "/timeseries.svg", ts));
  if (flightViewerAvailable()) report(writeFlightHtml(record, sub + "/flight.html"));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Table II: KinoJGM against Kino-RS + NMPC and Kino-RS + GP-MPC in closed loop", "table2_closed_loop"};
  cli::addVersion(app);
  cli::SeedRange seeds{1, 50};
  int obstacles = 249;
  std::string shard = "0/1", out_dir = "table2";
  std::vector<std::string> merge;
  double time_limit = 60.0;
  std::vector<std::string> methods(std::begin(kMethods), std::end(kMethods));
  long long pictures_seed = -1;
  cli::addSeedRangeOption(app, "--seeds", &seeds, "seeds flown by every case and method");
  app.add_option("--obstacles", obstacles, "trunks in the 40 x 40 m forest")->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--shard", shard, "I/N: fly the flights whose index % N == I")->capture_default_str();
  app.add_option("--out-dir", out_dir, "directory of the JSON lines, aggregate.json and table.md")->capture_default_str();
  app.add_option("--merge", merge, "aggregate these JSON-lines files (no flight)");
  app.add_option("--time-limit", time_limit, "flight limit [s]")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--methods", methods, "fly only these methods (comma-separated)")
      ->delimiter(',')
      ->check(CLI::IsMember({"kinojgm", "wu2021", "zhou_gpmpc"}))
      ->capture_default_str();
  app.add_option("--pictures", pictures_seed,
                 "record this seed's flights and write DIR/pictures/<case>_<method>/{top.svg, timeseries.svg, "
                 "flight.html} (the paper's Fig. 7 and 8 and the 3-D viewer)")
      ->check(CLI::NonNegativeNumber);
  if (const int rc = cli::parse(app, argc, argv); rc >= 0) return rc;
  ::mkdir(out_dir.c_str(), 0755);
  if (!merge.empty()) {
    bool ok = true;
    const std::vector<json> lines = readLines(merge, &ok);
    if (!ok) return 1;
    return aggregate(lines, out_dir);
  }
  int si = 0, sn = 1;
  char tail;
  if (std::sscanf(shard.c_str(), "%d/%d%c", &si, &sn, &tail) != 2 || sn < 1 || si < 0 || si >= sn) {
    std::cerr << "table2_closed_loop: --shard: expected I/N with 0 <= I < N, got " << shard << "\n";
    return cli::kUsageError;
  }
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  const std::string path = out_dir + "/flights-" + std::to_string(si) + "of" + std::to_string(sn) + ".jsonl";
  std::ofstream out(path, std::ios::trunc);
  if (!out) {
    std::cerr << "table2_closed_loop: cannot write " << path << "\n";
    return 1;
  }
  const bool tty = isatty(STDERR_FILENO);
  std::vector<json> lines;
  std::size_t index = 0, total = 0, done = 0, ok = 0;
  auto flown = [&](const char* m) { return std::find(methods.begin(), methods.end(), m) != methods.end(); };
  std::size_t n_methods = 0;
  for (const char* m : kMethods) n_methods += flown(m);
  const std::size_t all = std::size(kCases) * n_methods * seeds.count();
  for (std::size_t k = 0; k < all; ++k) total += (k % sn == static_cast<std::size_t>(si));
  index = 0;
  Stopwatch clock;
  for (const Case& c : kCases) {
    for (const char* m : kMethods) {
      if (!flown(m)) continue;
      for (std::uint64_t s = seeds.first; s <= seeds.last && !g_stop; ++s) {
        if (index++ % sn != static_cast<std::size_t>(si)) continue;
        FlightScenario sc = FlightScenario::forestScenario(obstacles, s, c.n_f);
        sc.time_limit = time_limit;
        const bool pictures = pictures_seed >= 0 && s == static_cast<std::uint64_t>(pictures_seed);
        sc.record = pictures;
        const Result<FlightResult> r = runFlight(sc, preset(m));
        if (pictures && r) writePictures(*r, out_dir, c.name, m, s);
        json j = flightLine(c.name, m, s, r);
        out << j.dump() << "\n" << std::flush;
        ok += j.value("success", false);
        lines.push_back(std::move(j));
        ++done;
        if (tty) {
          const double left = clock.seconds() / done * (total - done);
          std::fprintf(stderr, "\r  %zu / %zu flights, %zu successes, about %.0f s left ", done, total, ok, left);
        }
      }
    }
  }
  if (tty) std::fprintf(stderr, "\n");
  std::cerr << "table2_closed_loop: " << done << " flights in " << clock.seconds() << " s -> " << path
            << (g_stop ? " (interrupted)" : "") << "\n";
  if (sn == 1) return aggregate(lines, out_dir);
  return g_stop ? 130 : 0;
}
