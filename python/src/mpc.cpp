// Python bindings: QuadrotorModel, Mpc (NMPC) and GpMpc.
#include "common.hpp"

#include "kinojgm/gp.hpp"
#include "kinojgm/model.hpp"
#include "kinojgm/mpc.hpp"

namespace kinojgm {
namespace python {

using namespace py::literals;

std::vector<MpcReferencePoint> toReference(const Eigen::Ref<const RowMatrixX3>& p, const py::object& v,
                                           const py::object& q, const py::object& w) {
  const auto n = static_cast<std::size_t>(p.rows());
  std::vector<MpcReferencePoint> ref(n);
  RowMatrixX3 V = RowMatrixX3::Zero(p.rows(), 3), W = RowMatrixX3::Zero(p.rows(), 3);
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> Q(p.rows(), 4);
  Q.setZero();
  Q.col(0).setOnes();
  if (!v.is_none()) V = v.cast<RowMatrixX3>();
  if (!w.is_none()) W = w.cast<RowMatrixX3>();
  if (!q.is_none()) Q = q.cast<Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>>();
  if (V.rows() != p.rows() || W.rows() != p.rows() || Q.rows() != p.rows())
    raise(Status::kInvalidArgument, "set_reference: p, v, q and w need the same number of rows");
  for (std::size_t k = 0; k < n; ++k) {
    const auto i = static_cast<Eigen::Index>(k);
    ref[k].p = p.row(i).transpose();
    ref[k].v = V.row(i).transpose();
    ref[k].q = toQuat(Q.row(i).transpose());
    ref[k].w = W.row(i).transpose();
  }
  return ref;
}

py::dict solutionDict(const MpcSolution& s) {
  Eigen::Matrix<double, Eigen::Dynamic, 13, Eigen::RowMajor> X(static_cast<Eigen::Index>(s.x.size()), 13);
  for (std::size_t k = 0; k < s.x.size(); ++k) X.row(static_cast<Eigen::Index>(k)) = s.x[k].transpose();
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> U(static_cast<Eigen::Index>(s.u.size()), 4);
  for (std::size_t k = 0; k < s.u.size(); ++k) U.row(static_cast<Eigen::Index>(k)) = s.u[k].transpose();
  return py::dict("status"_a = std::string(toString(s.status)), "message"_a = s.message, "ok"_a = bool(s),
                  "fallback"_a = s.fallback, "u0"_a = s.u0, "x"_a = X, "u"_a = U,
                  "sqp_iterations"_a = s.sqp_iterations, "qp_iterations"_a = s.qp_iterations, "cost"_a = s.cost,
                  "slack_max"_a = s.slack_max, "time_s"_a = s.time_s);
}

template <class M>
py::class_<M> bindMpc(py::module_& m, const char* name, const char* doc) {
  py::class_<M> cls(m, name, doc);
  cls.def_property_readonly("horizon", &M::horizon)
      .def_property_readonly("dt", [](const M& mpc) { return mpc.options().dt; }, "Shooting interval [s].")
      .def(
          "set_reference",
          [](M& mpc, const Eigen::Ref<const RowMatrixX3>& p, const py::object& v, const py::object& q,
             const py::object& w) { check(mpc.setReference(toReference(p, v, q, w))); },
          "p"_a, "v"_a = py::none(), "q"_a = py::none(), "w"_a = py::none(),
          "Sets the N + 1 reference points: positions p (N+1, 3) [m], optionally velocities v [m/s], attitudes q "
          "(N+1, 4) (w, x, y, z; default level) and body rates w [rad/s] (default 0).")
      .def(
          "set_flat_reference",
          [](M& mpc, const Eigen::Ref<const RowMatrixX3>& p, const Eigen::Ref<const RowMatrixX3>& v,
             const Eigen::Ref<const RowMatrixX3>& a, const Eigen::Ref<const RowMatrixX3>& j, const Vec3& a_ext) {
            if (v.rows() != p.rows() || a.rows() != p.rows() || j.rows() != p.rows())
              raise(Status::kInvalidArgument, "set_flat_reference: p, v, a, j need the same number of rows");
            std::vector<MpcReferencePoint> ref(static_cast<std::size_t>(p.rows()));
            for (Eigen::Index k = 0; k < p.rows(); ++k)
              ref[static_cast<std::size_t>(k)] = flatReferencePoint(p.row(k).transpose(), v.row(k).transpose(),
                                                                    a.row(k).transpose(), j.row(k).transpose(), 0.0,
                                                                    0.0, a_ext);
            check(mpc.setReference(ref));
          },
          "p"_a, "v"_a, "a"_a, "j"_a, "a_ext"_a = Vec3::Zero().eval(),
          "Reference from the flat outputs (position, velocity, acceleration, jerk; yaw 0) under an external "
          "acceleration a_ext [m/s^2] (the attitude follows from the thrust direction).")
      .def(
          "set_polytope",
          [](M& mpc, int k, const Eigen::Matrix<double, Eigen::Dynamic, 3>& A, const Eigen::VectorXd& b) {
            check(mpc.setPolytope(k, A, b));
          },
          "k"_a, "A"_a, "b"_a, "Soft corridor {p : A p <= b} (A (m, 3), b (m,)) for stage k in 1..N.")
      .def("clear_polytopes", &M::clearPolytopes)
      .def("reset", &M::reset, "Forgets the warm start.")
      .def(
          "step",
          [](M& mpc, const State13& x0, const Vec3& e_f) {
            requireFinite(x0, "step: x0");
            return solutionDict(mpc.step(x0, e_f));
          },
          "x0"_a, "e_f"_a = Vec3::Zero().eval(),
          "One real-time iteration (preparation + feedback) from state x0 (13,) with external force e_f [N]. "
          "Returns the solution as a dict (status, u0 (4,) [N], x (N+1, 13), u (N, 4), iterations, times).")
      .def(
          "step_u0",
          [](M& mpc, const State13& x0, const Vec3& e_f) {
            requireFinite(x0, "step_u0: x0");
            return Eigen::Vector4d(mpc.step(x0, e_f).u0);
          },
          "x0"_a, "e_f"_a = Vec3::Zero().eval(), "step(), returning only u0 (4,) [N] (the cheapest call).")
      .def(
          "solve",
          [](M& mpc, const State13& x0, const Vec3& e_f) {
            requireFinite(x0, "solve: x0");
            return solutionDict(mpc.solve(x0, e_f));
          },
          "x0"_a, "e_f"_a = Vec3::Zero().eval(), "Full SQP to convergence (or its iteration limit).");
  return cls;
}

void bindModelAndMpc(py::module_& m) {
  py::class_<QuadrotorParams>(m, "QuadrotorParams", "Quadrotor parameters (RotorS hummingbird defaults).")
      .def(py::init<>())
      .def_readwrite("mass", &QuadrotorParams::mass, "[kg]")
      .def_readwrite("arm_length", &QuadrotorParams::arm_length, "[m]")
      .def_readwrite("min_thrust", &QuadrotorParams::min_thrust, "Per rotor [N].")
      .def_readwrite("max_thrust", &QuadrotorParams::max_thrust, "Per rotor [N].")
      .def_readwrite("gravity", &QuadrotorParams::gravity, "[m/s^2]");

  using Model = QuadrotorModel<double>;
  py::class_<Model>(m, "QuadrotorModel",
                    "The paper's 13-state quadrotor: x = [p_W, v_W, q_W_B (w, x, y, z), w_B], u = 4 rotor thrusts [N].")
      .def(py::init([](const QuadrotorParams& p) {
             check(p.validate());
             return Model(p);
           }),
           "params"_a = QuadrotorParams())
      .def("step", [](const Model& mo, const State13& x, const Eigen::Vector4d& u, const Vec3& e_f,
                      double dt) { return State13(mo.rk4Step(x, u, e_f, dt)); },
           "x"_a, "u"_a, "e_f"_a = Vec3::Zero().eval(), "dt"_a = 0.05,
           "One RK4 step of dt [s] with thrusts u [N] and external force e_f [N] (world frame).")
      .def("derivative", [](const Model& mo, const State13& x, const Eigen::Vector4d& u,
                            const Vec3& e_f) { return State13(mo.derivative(x, u, e_f)); },
           "x"_a, "u"_a, "e_f"_a = Vec3::Zero().eval(), "dx/dt.")
      .def_static("hover_state", [](const Vec3& p) { return State13(Model::hoverState(p)); },
                  "p"_a = Vec3::Zero().eval(), "At rest, level, at p [m].")
      .def("hover_input", [](const Model& mo) { return Eigen::Vector4d(mo.hoverInput()); }, "Hover thrusts [N].");

  py::class_<MpcOptions>(m, "MpcOptions", "Options of Mpc / GpMpc.")
      .def(py::init<>())
      .def_readwrite("horizon", &MpcOptions::horizon, "N shooting intervals.")
      .def_readwrite("dt", &MpcOptions::dt, "Shooting interval T_s [s].")
      .def_readwrite("input_weight", &MpcOptions::input_weight)
      .def_readwrite("max_speed", &MpcOptions::max_speed, "Soft speed limit [m/s] (0: none).")
      .def_readwrite("max_polytope_faces", &MpcOptions::max_polytope_faces)
      .def_readwrite("sqp_max_iterations", &MpcOptions::sqp_max_iterations)
      .def_readwrite("time_budget_s", &MpcOptions::time_budget_s, "[s] (0: none).");

  bindMpc<Mpc<>>(m, "Mpc", "Nominal NMPC (Wu et al. 2021): multiple shooting, SQP-RTI over a Riccati IPM.")
      .def(py::init([](const MpcOptions& o, const QuadrotorParams& p) {
             check(o.validate());
             check(p.validate());
             return std::make_unique<Mpc<>>(o, p);
           }),
           "options"_a = MpcOptions(), "params"_a = QuadrotorParams());
  bindMpc<Mpc<ResidualModel>>(m, "GpMpc", "GP-MPC: the NMPC with a fitted ResidualModel added to the dynamics.")
      .def(py::init([](const ResidualModel& gp, const MpcOptions& o, const QuadrotorParams& p) {
             check(o.validate());
             check(p.validate());
             if (!gp.fitted()) raise(Status::kInvalidArgument, "GpMpc: the residual model is not fitted");
             return std::make_unique<Mpc<ResidualModel>>(o, p, gp);
           }),
           "residual"_a, "options"_a = MpcOptions(), "params"_a = QuadrotorParams());
}


}  // namespace python
}  // namespace kinojgm
