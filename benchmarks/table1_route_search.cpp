// table1_route_search: the paper's Table I (route search on known forests), Kino-JSS
// (KinoJss) against Kino-RS (KinoRs, Zhou et al. 2019), side by side with the paper's
// published figures.
//
//   table1_route_search [--maps K] [--queries Q] [--seed S] [--budget-ms B]
//                       [--max-expansions N] [--densities 499,249,149]
//                       [--baseline fastplanner|euclidean|both]
//                       [--grid-weight W] [--json FILE]
//
// Defaults: 10 maps x 20 queries per density, seed 1, a 1000 ms budget (so that the
// table compares speed rather than cut-offs), grid weight 1 (shortest geodesics),
// both baselines.
// --baseline chooses the Kino-RS variants run beside Kino-JSS on the same queries:
//   euclidean    `kino_rs`: KinoRs's defaults (Fast-Planner's launch parameters with
//                Euclidean limits |v| <= v_max, |a| <= a_max, every primitive checked
//                half a voxel apart, the checked shot); the Table I baseline until
//                issue 11.
//   fastplanner  `kino_rs_fp`: the strengthened baseline of issue 11, as close to
//                Fast-Planner's own search as the library goes: per-axis limits
//                (LimitNorm::kPerAxis: |v_i| <= v_max, inputs |u_i| <= a_max) and
//                check_num = 5 collision samples per primitive
//                (KinoRsParams::primitive_samples = 5), with our checked final shot
//                (limits per axis, collision checked densely). Its routes may exceed
//                the Euclidean limits by up to sqrt(3) and may cut an inflated
//                corner between samples, so it is scored twice: "success" is
//                DESIGN.md's test (Euclidean limits) like every planner's, "own-limit
//                success" the same test with its per-axis limits.
//   both         (default) both of them.
// --max-expansions N is the work-bounded mode: every planner gets the same cap of N
// expansions (SearchParams::max_expansions) and, unless --budget-ms is also given, no
// wall-clock budget, so that its success figures do not depend on machine load.
// The JSON lists every query with each planner's status, time, expansions and time
// per expansion (time / max(1, expansions)), so runs can be compared query by query.
// Scenarios (benchmarks/route_scenarios.hpp, DESIGN.md): 40 x 40 x 5 m forests, queries
// at rest >= 30 m apart with z in [1, 4] m on the known map, the 2 m around start and
// goal kept clear. A query is solvable when GridAstar (26-connected, no corner cutting,
// on the map's inflated voxels) connects it; both planners run on solvable queries only.
// Time statistics are over all solvable queries, whatever the outcome (a failure
// counts with the time it took); cost, duration and length over successful routes.
// The map is a VoxelMap loaded with the whole forest (known map), 0.1 m voxels, 0.3 m
// inflation (its voxel-gap guarantee keeps a 0.25 m vehicle clear, see
// route_scenarios.hpp). Progress goes to stderr, the tables to stdout.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kinojgm_cli.hpp"
#include "route_scenarios.hpp"

namespace {
using namespace kinojgm;

struct Options {
  int maps{10};
  int queries{20};
  std::uint64_t seed{1};
  double budget_ms{1000.0};
  bool budget_given{false};
  std::size_t max_expansions{0};  ///< 0: unlimited
  std::vector<int> densities{499, 249, 149};
  std::string baseline{"both"};
  double grid_weight{1.0};
  std::string json;
};

// The command line (examples/kinojgm_cli.hpp); -1 to go on, else the exit status.
int parseArgs(int argc, char** argv, Options* o) {
  CLI::App app{"The paper's Table I: Kino-JSS against Kino-RS on known random forests (40 x 40 x 5 m), "
               "side by side with the paper's figures. Tables to stdout, progress to stderr.",
               "table1_route_search"};
  cli::addVersion(app);
  app.add_option("--maps", o->maps, "forests per density")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--queries", o->queries, "start-goal queries per forest")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cli::addSeedOption(app, "--seed", &o->seed, "seed of the forests and queries");
  CLI::Option* budget = app.add_option("--budget-ms", o->budget_ms, "wall-clock budget per search [ms]")
                            ->check(CLI::PositiveNumber)
                            ->capture_default_str();
  app.add_option("--max-expansions", o->max_expansions,
                 "work bound per search (0: none); without --budget-ms it also removes the wall-clock budget")
      ->capture_default_str();
  app.add_option("--densities", o->densities, "obstacle counts, comma-separated")
      ->delimiter(',')
      ->check(CLI::Range(0, 5000))
      ->default_str("499,249,149");
  app.add_option("--baseline", o->baseline,
                 "Kino-RS variants beside Kino-JSS: fastplanner (per-axis limits, 5 collision samples per "
                 "primitive), euclidean (KinoRs's defaults), both")
      ->check(CLI::IsMember({"fastplanner", "euclidean", "both"}))
      ->capture_default_str();
  app.add_option("--grid-weight", o->grid_weight, "GridAstar heuristic weight (>= 1; 1: shortest geodesics)")
      ->check(CLI::Range(1.0, 1e9))
      ->capture_default_str();
  app.add_option("--json", o->json, "also write every query's outcome to this JSON file");
  const int code = cli::parse(app, argc, argv);
  o->budget_given = budget->count() > 0;
  return code;
}

struct Stat {
  double mean{0}, stddev{0}, max{0}, median{0};
  std::size_t n{0};
};

Stat summarise(std::vector<double> x) {
  Stat s;
  s.n = x.size();
  if (x.empty()) return s;
  double sum = 0;
  for (double v : x) sum += v;
  s.mean = sum / x.size();
  double ss = 0;
  for (double v : x) ss += (v - s.mean) * (v - s.mean);
  s.stddev = x.size() > 1 ? std::sqrt(ss / (x.size() - 1)) : 0.0;
  std::sort(x.begin(), x.end());
  s.max = x.back();
  s.median = x.size() % 2 ? x[x.size() / 2] : 0.5 * (x[x.size() / 2 - 1] + x[x.size() / 2]);
  return s;
}

/// One planner's outcome on one query.
struct Run {
  bool success{false};
  bool own_success{false};  ///< success with the planner's own limit norm (per axis for kino_rs_fp)
  Status status{Status::kNoPath};
  double time_ms{0}, cost{0}, duration{0}, length{0};
  double route_cost{0};  ///< Control cost of the returned route (partial ones too).
  std::size_t expanded{0}, generated{0}, collision_checks{0};
  int map{0}, query{0};  ///< Map index and query index within the map.
  /// Wall time per expansion [us] (the whole search's time over max(1, expansions)).
  double usPerExpansion() const { return 1e3 * time_ms / static_cast<double>(std::max<std::size_t>(1, expanded)); }
};

/// Everything measured for one (density, planner).
struct Cell {
  int queries{0};
  int solvable{0};
  std::vector<Run> runs;  ///< One per solvable query, in order.
};

/// One planner of the table: KinoJss or a KinoRs variant, with its parameters.
struct Planner {
  const char* name;
  bool jss;
  SearchParams sp;
};

/// The paper's published figures (i7-8550U), as far as the issue quotes them.
struct PaperRow {
  int obstacles;
  double jss_time, rs_time;  ///< mean ms
  double jss_success, rs_success;  ///< %, < 0 unknown
};
const PaperRow kPaper[3] = {{499, 17.4, 70.4, 79.6, 78.6}, {249, 13.2, 39.7, -1, -1}, {149, 11.0, 23.6, -1, -1}};

void progress(int density, int k, int maps, int q, int queries, int solvable, const std::vector<Planner>& planners,
              const std::vector<int>& ok) {
  std::fprintf(stderr, "\r[%3d obstacles] map %2d/%d query %2d/%d | solvable %3d", density, k + 1, maps, q + 1,
               queries, solvable);
  for (std::size_t p = 0; p < planners.size(); ++p) std::fprintf(stderr, " | %s ok %3d", planners[p].name, ok[p]);
  std::fprintf(stderr, " ");
  std::fflush(stderr);
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  if (const int code = parseArgs(argc, argv, &opt); code >= 0) return code;
  SearchParams sp;
  sp.time_budget = opt.budget_ms * 1e-3;
  sp.max_expansions = opt.max_expansions;
  if (opt.max_expansions > 0 && !opt.budget_given) sp.time_budget = 0.0;  // work-bounded only
  GridAstarParams gp;
  gp.heuristic_weight = opt.grid_weight;

  std::vector<Planner> planners{{"kino_jss", true, sp}};
  if (opt.baseline != "fastplanner") planners.push_back({"kino_rs", false, sp});
  if (opt.baseline != "euclidean") {
    SearchParams fp = sp;
    fp.kino_rs.limit_norm = LimitNorm::kPerAxis;
    fp.kino_rs.primitive_samples = 5;
    planners.push_back({"kino_rs_fp", false, fp});
  }
  const std::size_t np = planners.size();

  // One searcher per planner, re-pointed at every query's map (setMap), so that their
  // workspaces are allocated once (construction is not part of the timed search).
  std::vector<std::unique_ptr<KinoJss<bench::RouteMap>>> jss(np);
  std::vector<std::unique_ptr<KinoRs<bench::RouteMap>>> rs(np);
  std::unique_ptr<GridAstar<bench::RouteMap>> grid;
  const std::unique_ptr<bench::RouteMap> map = bench::makeMap();

  std::vector<Cell> cells(opt.densities.size() * np);
  std::vector<double> geodesic_ratio(opt.densities.size(), 0.0);
  for (std::size_t di = 0; di < opt.densities.size(); ++di) {
    const int density = opt.densities[di];
    Cell* row = &cells[np * di];
    std::vector<int> ok(np, 0);
    int solvable = 0;
    double ratio_sum = 0.0;
    for (int k = 0; k < opt.maps; ++k) {
      const std::uint64_t mseed = bench::mapSeed(opt.seed, density, k);
      const std::vector<bench::Query> queries = bench::makeQueries(mseed, opt.queries);
      for (int qi = 0; qi < opt.queries; ++qi) {
        const bench::Query& q = queries[qi];
        progress(density, k, opt.maps, qi, opt.queries, solvable, planners, ok);
        const ObstacleWorld world = bench::makeForest(mseed, density, q);
        bench::loadMap(world, map.get());
        for (std::size_t p = 0; p < np; ++p) ++row[p].queries;
        if (!grid) {
          grid = std::make_unique<GridAstar<bench::RouteMap>>(*map, gp);
          for (std::size_t p = 0; p < np; ++p) {
            if (planners[p].jss)
              jss[p] = std::make_unique<KinoJss<bench::RouteMap>>(*map, planners[p].sp);
            else
              rs[p] = std::make_unique<KinoRs<bench::RouteMap>>(*map, planners[p].sp);
          }
        }
        const GridPath path = grid->search(q.start, q.goal);
        if (!path.ok()) continue;
        ++solvable;
        for (std::size_t p = 0; p < np; ++p) ++row[p].solvable;
        ratio_sum += path.length / (q.goal - q.start).norm();
        KinoState start;
        start.p = q.start;
        for (std::size_t p = 0; p < np; ++p) {
          const Planner& pl = planners[p];
          SearchResult r;
          KinoState goal;
          goal.p = q.goal;
          if (pl.jss)
            jss[p]->search(start, goal, Vec3::Zero(), &r);
          else
            rs[p]->search(start, goal, Vec3::Zero(), &r);
          Run run;
          run.status = r.status;
          run.success = bench::searchSucceeded(r, world, q, Vec3::Zero(), pl.sp);
          run.own_success = pl.sp.kino_rs.limit_norm == LimitNorm::kPerAxis && !pl.jss
                                ? bench::searchSucceeded(r, world, q, Vec3::Zero(), pl.sp, LimitNorm::kPerAxis)
                                : run.success;
          run.time_ms = 1e3 * r.stats.time_s;
          run.expanded = r.stats.expanded;
          run.generated = r.stats.generated;
          run.collision_checks = r.stats.collision_checks;
          run.route_cost = r.route.controlCost();
          run.map = k;
          run.query = qi;
          if (run.own_success) {
            run.cost = r.route.controlCost();
            run.duration = r.route.duration();
            run.length = r.route.length();
          }
          ok[p] += run.success;
          row[p].runs.push_back(run);
        }
      }
    }
    geodesic_ratio[di] = solvable ? ratio_sum / solvable : 0.0;
    progress(density, opt.maps - 1, opt.maps, opt.queries - 1, opt.queries, solvable, planners, ok);
    std::fprintf(stderr, "\n");
  }

  // ------------------------------------------------------------------ markdown
  char bound[96];
  if (sp.time_budget > 0 && opt.max_expansions > 0)
    std::snprintf(bound, sizeof bound, "budget %.0f ms, at most %zu expansions", opt.budget_ms, opt.max_expansions);
  else if (opt.max_expansions > 0)
    std::snprintf(bound, sizeof bound, "work-bounded: at most %zu expansions, no time budget", opt.max_expansions);
  else
    std::snprintf(bound, sizeof bound, "budget %.0f ms", opt.budget_ms);
  std::printf("## Table I: route search on known forests (%d maps x %d queries, seed %llu, %s)\n\n", opt.maps,
              opt.queries, static_cast<unsigned long long>(opt.seed), bound);
  std::printf("| obstacles | planner | queries | solvable | success | own-limit success | "
              "time mean / std / max / median [ms] | p95 [ms] | "
              "time on success [ms] | control cost mean / std / max | duration [s] | length [m] | expanded mean / median | "
              "time per expansion mean / median [us] |\n");
  std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
  struct Agg {
    Stat time, time_ok, cost, duration, length, expanded, us_per_exp;
    double p95{0};
    double success_rate{0}, own_success_rate{0};
  };
  std::vector<Agg> agg(cells.size());
  for (std::size_t c = 0; c < cells.size(); ++c) {
    std::vector<double> t, t_ok, cost, dur, len, exp, upe;
    int ok = 0, own_ok = 0;
    for (const Run& r : cells[c].runs) {
      t.push_back(r.time_ms);
      exp.push_back(static_cast<double>(r.expanded));
      upe.push_back(r.usPerExpansion());
      ok += r.success;
      if (r.own_success) {
        ++own_ok;
        t_ok.push_back(r.time_ms);
        cost.push_back(r.cost);
        dur.push_back(r.duration);
        len.push_back(r.length);
      }
    }
    Agg& a = agg[c];
    a.time = summarise(t);
    if (!t.empty()) {
      std::sort(t.begin(), t.end());
      a.p95 = t[std::min(t.size() - 1, static_cast<std::size_t>(std::ceil(0.95 * t.size())) - 1)];
    }
    a.time_ok = summarise(t_ok);
    a.cost = summarise(cost);
    a.duration = summarise(dur);
    a.length = summarise(len);
    a.expanded = summarise(exp);
    a.us_per_exp = summarise(upe);
    a.success_rate = cells[c].solvable ? 100.0 * ok / cells[c].solvable : 0.0;
    a.own_success_rate = cells[c].solvable ? 100.0 * own_ok / cells[c].solvable : 0.0;
    std::printf("| %d | %s | %d | %d | %.1f %% | %.1f %% | %.1f / %.1f / %.1f / %.1f | %.1f | %.1f | %.1f / %.1f / %.1f | "
                "%.1f | %.1f | %.0f / %.0f | %.1f / %.1f |\n",
                opt.densities[c / np], planners[c % np].name, cells[c].queries, cells[c].solvable, a.success_rate,
                a.own_success_rate, a.time.mean, a.time.stddev, a.time.max, a.time.median, a.p95, a.time_ok.mean,
                a.cost.mean, a.cost.stddev, a.cost.max, a.duration.mean, a.length.mean, a.expanded.mean,
                a.expanded.median, a.us_per_exp.mean, a.us_per_exp.median);
  }
  std::printf("\n(success: DESIGN.md's test, Euclidean limits; own-limit success: the same with the limit norm the "
              "planner searches with, per axis for kino_rs_fp; time on success, cost, duration and length over own-limit "
              "successes)\n");

  std::printf("\n### Kino-JSS against each Kino-RS baseline, same queries\n\n");
  std::printf("| obstacles | baseline | mean time ratio (RS / JSS) | median time ratio | both solved (own limits) | "
              "control cost ratio (JSS / RS, paired mean) | paired median expansions RS / JSS | "
              "mean geodesic / straight-line length |\n");
  std::printf("| --- | --- | --- | --- | --- | --- | --- | --- |\n");
  for (std::size_t di = 0; di < opt.densities.size(); ++di) {
    const Cell& j = cells[np * di];
    const Agg& aj = agg[np * di];
    for (std::size_t p = 1; p < np; ++p) {
      const Cell& r = cells[np * di + p];
      const Agg& ar = agg[np * di + p];
      double cj = 0, cr = 0;
      std::vector<double> ej, er;
      int both = 0;
      for (std::size_t i = 0; i < j.runs.size(); ++i)
        if (j.runs[i].own_success && r.runs[i].own_success) {
          ++both;
          cj += j.runs[i].cost;
          cr += r.runs[i].cost;
          ej.push_back(static_cast<double>(j.runs[i].expanded));
          er.push_back(static_cast<double>(r.runs[i].expanded));
        }
      std::printf("| %d | %s | %.1fx | %.1fx | %d | %.3f | %.0f / %.0f | %.2f |\n", opt.densities[di],
                  planners[p].name, aj.time.mean > 0 ? ar.time.mean / aj.time.mean : 0.0,
                  aj.time.median > 0 ? ar.time.median / aj.time.median : 0.0, both, cr > 0 ? cj / cr : 0.0,
                  summarise(er).median, summarise(ej).median, geodesic_ratio[di]);
    }
  }

  std::printf("\n### The paper's Table I (i7-8550U), as quoted in issue 4\n\n");
  std::printf("| obstacles | Kino-JSS time mean [ms] | Kino-RS time mean [ms] | ratio | Kino-JSS success | Kino-RS success |\n");
  std::printf("| --- | --- | --- | --- | --- | --- |\n");
  for (const PaperRow& p : kPaper) {
    char js[32] = "n/a", rs[32] = "n/a";
    if (p.jss_success >= 0) std::snprintf(js, sizeof js, "%.1f %%", p.jss_success);
    if (p.rs_success >= 0) std::snprintf(rs, sizeof rs, "%.1f %%", p.rs_success);
    std::printf("| %d | %.1f | %.1f | %.1fx | %s | %s |\n", p.obstacles, p.jss_time, p.rs_time, p.rs_time / p.jss_time,
                js, rs);
  }

  // ------------------------------------------------------------------ JSON
  if (!opt.json.empty()) {
    using nlohmann::ordered_json;
    ordered_json doc;
    doc["maps"] = opt.maps;
    doc["queries_per_map"] = opt.queries;
    doc["seed"] = opt.seed;
    doc["budget_ms"] = 1e3 * sp.time_budget;
    doc["max_expansions"] = opt.max_expansions;
    doc["baseline"] = opt.baseline;
    doc["scenarios"] = ordered_json::array();
    for (std::size_t c = 0; c < cells.size(); ++c) {
      const Agg& a = agg[c];
      ordered_json cell;
      const Planner& pl = planners[c % np];
      cell["obstacles"] = opt.densities[c / np];
      cell["planner"] = pl.name;
      const bool per_axis = !pl.jss && pl.sp.kino_rs.limit_norm == LimitNorm::kPerAxis;
      cell["limit_norm"] = per_axis ? "per_axis" : "euclidean";
      if (!pl.jss) cell["primitive_samples"] = pl.sp.kino_rs.primitive_samples;
      cell["queries"] = cells[c].queries;
      cell["solvable"] = cells[c].solvable;
      cell["success_rate"] = a.success_rate / 100.0;
      cell["own_limit_success_rate"] = a.own_success_rate / 100.0;
      cell["time_ms"] = {{"mean", a.time.mean},     {"std", a.time.stddev}, {"max", a.time.max},
                         {"median", a.time.median}, {"p95", a.p95}};
      cell["time_ms_success"] = {{"mean", a.time_ok.mean}};
      cell["control_cost"] = {{"mean", a.cost.mean}, {"std", a.cost.stddev}, {"max", a.cost.max}};
      cell["duration_s"] = {{"mean", a.duration.mean}};
      cell["length_m"] = {{"mean", a.length.mean}};
      cell["expanded"] = {{"mean", a.expanded.mean}, {"median", a.expanded.median}};
      cell["us_per_expansion"] = {{"mean", a.us_per_exp.mean}, {"median", a.us_per_exp.median}};
      ordered_json runs = ordered_json::array();
      for (const Run& r : cells[c].runs) {
        runs.push_back({{"map", r.map},
                        {"query", r.query},
                        {"status", std::string(toString(r.status))},
                        {"success", r.success},
                        {"own_limit_success", r.own_success},
                        {"time_ms", r.time_ms},
                        {"expanded", r.expanded},
                        {"us_per_expansion", r.usPerExpansion()},
                        {"generated", r.generated},
                        {"collision_checks", r.collision_checks},
                        {"control_cost", r.cost},
                        {"route_cost", r.route_cost}});
      }
      cell["runs"] = std::move(runs);
      doc["scenarios"].push_back(std::move(cell));
    }
    std::ofstream f(opt.json);
    f << doc.dump(1) << "\n";
    if (!f) {
      std::fprintf(stderr, "table1_route_search: cannot write %s\n", opt.json.c_str());
      return 1;
    }
  }
  return 0;
}
