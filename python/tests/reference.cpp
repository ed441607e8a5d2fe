// kinojgm_py_reference: the C++ side of the Python tests and of the binding-overhead
// measurement. It runs fixed computations on inputs that python/tests/scenario.py
// builds identically from Python, and prints the results as JSON.
//
//   kinojgm_py_reference                       the reference results (with one short
//                                              closed-loop flight)
//   kinojgm_py_reference --bench R             also the median times of R repetitions of
//                                              one KinoJss search and of 50 Mpc steps
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <nlohmann/json.hpp>
#include <vector>

#include "kinojgm/kinojgm.hpp"
#include "searchers.hpp"  // the module's instantiation of the searchers (python/instances/)

using namespace kinojgm;
using nlohmann::json;

namespace {

// python/tests/scenario.py mirrors every constant here.
ForestParams forestParams() {
  ForestParams f;
  f.size = Vec3(20.0, 20.0, 4.0);
  f.num_obstacles = 40;
  f.seed = 3;
  f.clear_zones = {Vec3(-8, -8, 1.5), Vec3(8, 8, 1.5)};
  return f;
}
VoxelMapParams mapParams() {
  VoxelMapParams p;
  p.resolution = 0.1;
  p.window_size = Vec3(20.0, 20.0, 4.5);
  p.z_min = -0.5;
  p.inflation = 0.3;
  return p;
}
SearchParams searchParams() {
  SearchParams s;
  s.time_budget = 0.0;
  s.max_expansions = 20000;
  return s;
}
const Vec3 kStart(-8, -8, 1.5), kGoal(8, 8, 1.5), kWind(0.0, 1.0, 0.0);

json routeJson(const SearchResult& r) {
  return {{"status", std::string(toString(r.status))}, {"duration", r.route.duration()},
          {"control_cost", r.route.controlCost()},     {"length", r.route.length()},
          {"expanded", r.stats.expanded},              {"end", {r.route.endPosition().x(), r.route.endPosition().y(), r.route.endPosition().z()}}};
}

void gpData(Eigen::MatrixXd* X, Eigen::VectorXd* y, Eigen::MatrixXd* Z) {
  const int n = 40;
  X->resize(n, 2);
  y->resize(n);
  for (int i = 0; i < n; ++i) {
    (*X)(i, 0) = -3.0 + 6.0 * i / (n - 1);
    (*X)(i, 1) = std::sin(1.0 * i);
    (*y)(i) = std::sin((*X)(i, 0)) + 0.1 * (*X)(i, 1);
  }
  Z->resize(5, 2);
  for (int i = 0; i < 5; ++i) {
    (*Z)(i, 0) = -2.5 + 1.25 * i;
    (*Z)(i, 1) = 0.3 - 0.2 * i;
  }
}

std::vector<MpcReferencePoint> hoverReference(int N) {
  std::vector<MpcReferencePoint> r(static_cast<std::size_t>(N + 1));
  for (auto& p : r) p.p = Vec3(0.0, 0.0, 1.0);
  return r;
}
// A short closed-loop flight (scenario.py: flight_scenario, flight_options): the
// KinoJGM preset with the nominal NMPC (no identification flight), 9 m through a sparse
// forest in wind, 12 s at most.
FlightScenario flightScenario() {
  FlightScenario s = FlightScenario::forestScenario(40, 2, Vec3(0.0, 1.0, 0.0));
  s.start = Vec3(-6.0, -6.0, 1.5);
  s.goal = Vec3(3.0, 3.0, 1.5);
  s.time_limit = 12.0;
  return s;
}
PipelineOptions flightOptions() {
  PipelineOptions o = kinojgmPreset();
  o.controller = ControllerKind::kNmpc;
  return o;
}

Mpc<>::State mpcStart() { return QuadrotorModel<double>::hoverState(Vec3(0.2, -0.1, 0.9)); }

double medianOf(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  int bench = 0;
  if (argc == 3 && !std::strcmp(argv[1], "--bench")) bench = std::atoi(argv[2]);
  json out;

  const ObstacleWorld world = makeRandomForest(forestParams()).value();
  out["forest"] = {{"cylinders", world.cylinders().size()},
                   {"first", {world.cylinders()[0].center_xy.x(), world.cylinders()[0].center_xy.y(),
                              world.cylinders()[0].radius}}};
  VoxelMap map(mapParams());
  out["map"] = {{"occupied_loaded", map.loadWorld(world)}};

  KinoJss<VoxelMap> jss(map, searchParams());
  KinoRs<VoxelMap> rs(map, searchParams());
  KinoState start;
  start.p = kStart;
  out["kino_jss"] = routeJson(jss.search(start, kGoal, kWind));
  out["kino_rs"] = routeJson(rs.search(start, kGoal, kWind));
  GridAstar<VoxelMap> grid(map);
  const GridPath gp = grid.search(kStart, kGoal);
  out["grid"] = {{"status", std::string(toString(gp.status))}, {"length", gp.length}, {"points", gp.points.size()}};

  Eigen::MatrixXd X, Z;
  Eigen::VectorXd y;
  gpData(&X, &y, &Z);
  GaussianProcess<RationalQuadraticKernel> rq(RationalQuadraticKernel(2));
  rq.fit(X, y);
  HyperOptOptions h;
  h.restarts = 1;
  h.max_evaluations = 100;
  rq.optimizeHyperparameters(h);
  Eigen::VectorXd mean, var;
  rq.predict(Z, &mean, &var);
  Eigen::VectorXd grad(2);
  const double m0 = rq.mean(Z.row(0).transpose(), grad);
  auto rows = [](const Eigen::MatrixXd& M) {
    std::vector<std::vector<double>> r(static_cast<std::size_t>(M.rows()));
    for (Eigen::Index i = 0; i < M.rows(); ++i) r[static_cast<std::size_t>(i)] = {M(i, 0), M(i, 1)};
    return r;
  };
  // The inputs themselves: numpy's sin need not round like glibc's.
  out["gp_data"] = {{"X", rows(X)}, {"y", std::vector<double>(y.data(), y.data() + y.size())}, {"Z", rows(Z)}};
  out["gp_rq"] = {{"lml", rq.logMarginalLikelihood()},
                  {"mean", std::vector<double>(mean.data(), mean.data() + mean.size())},
                  {"variance", std::vector<double>(var.data(), var.data() + var.size())},
                  {"mean0", m0},
                  {"grad0", {grad(0), grad(1)}},
                  {"sigma_f", rq.kernel().sigmaF()},
                  {"alpha", rq.kernel().alpha()}};
  GaussianProcess<SquaredExponentialKernel> se(SquaredExponentialKernel(SquaredExponentialKernel(1.0, Eigen::Vector2d(1.0, 2.0))));
  se.fit(X, y);
  se.predict(Z, &mean, &var);
  out["gp_se_fixed"] = {{"mean", std::vector<double>(mean.data(), mean.data() + mean.size())},
                        {"variance", std::vector<double>(var.data(), var.data() + var.size())}};

  const QuadrotorModel<double> model;
  Eigen::Vector4d u = model.hoverInput();
  u(0) += 0.3;
  const auto x1 = model.rk4Step(QuadrotorModel<double>::hoverState(Vec3(1, 2, 3)), u, Vec3(0.1, 0, 0), 0.05);
  out["model_step"] = std::vector<double>(x1.data(), x1.data() + 13);

  Mpc<> mpc;
  mpc.setReference(hoverReference(mpc.horizon()));
  std::vector<double> u0s;
  for (int k = 0; k < 3; ++k) {
    const MpcSolution& s = mpc.step(mpcStart(), Vec3::Zero());
    for (int i = 0; i < 4; ++i) u0s.push_back(s.u0(i));
  }
  out["mpc_u0"] = u0s;

  if (bench == 0) {
    const Result<FlightResult> f = runFlight(flightScenario(), flightOptions());
    if (!f) {
      std::cerr << "flight: " << f << "\n";
      return 1;
    }
    const Vec3 p_end = f->log.back().p;
    out["flight"] = {{"success", f->success},
                     {"reason", f->reason},
                     {"flight_time", f->flight_time},
                     {"samples", f->log.size()},
                     {"replans", f->replans},
                     {"path_length", f->path_length},
                     {"min_clearance", f->min_clearance},
                     {"e_f_rmse", f->e_f_rmse},
                     {"final_p", {p_end.x(), p_end.y(), p_end.z()}}};
  }

  if (bench > 0) {
    using Clock = std::chrono::steady_clock;
    std::vector<double> search_s, search_internal_s, step_s;
    for (int r = 0; r < bench; ++r) {
      const auto t0 = Clock::now();
      const SearchResult res = jss.search(start, kGoal, kWind);
      search_s.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
      if (!res.ok()) return 1;
      search_internal_s.push_back(res.stats.time_s);
      mpc.reset();
      mpc.setReference(hoverReference(mpc.horizon()));
      const auto t1 = Clock::now();
      for (int k = 0; k < 50; ++k) mpc.step(mpcStart(), Vec3::Zero());
      step_s.push_back(std::chrono::duration<double>(Clock::now() - t1).count() / 50.0);
    }
    out["bench"] = {{"repeats", bench},
                    {"kino_jss_search_s", medianOf(search_s)},
                    {"mpc_step_s", medianOf(step_s)},
                    {"kino_jss_search_samples_s", search_s},
                    {"kino_jss_internal_samples_s", search_internal_s},
                    {"mpc_step_samples_s", step_s}};
  }
  std::cout << out.dump(1) << "\n";
  return 0;
}
