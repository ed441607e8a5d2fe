// Python bindings: RQ and SE kernels, GaussianProcessRQ/SE, ResidualModel.
#include "common.hpp"

#include "kinojgm/gp.hpp"

namespace kinojgm {
namespace python {

using namespace py::literals;

template <class Kernel>
py::class_<GaussianProcess<Kernel>> bindGp(py::module_& m, const char* name, const char* doc) {
  using Gp = GaussianProcess<Kernel>;
  return py::class_<Gp>(m, name, doc)
      .def(py::init([](const Kernel& k, const GpOptions& o) {
             check(o.validate());
             return Gp(k, o);
           }),
           "kernel"_a, "options"_a = GpOptions())
      .def(
          "fit",
          [](Gp& gp, const Eigen::MatrixXd& X, const Eigen::VectorXd& y) {
            const FitReport r = gp.fit(X, y);
            if (!r) raise(r.status, r.message);
            return r.log_marginal_likelihood;
          },
          "X"_a, "y"_a,
          "Fits to inputs X (n, D) and targets y (n,) with the current hyper-parameters. Returns the log marginal "
          "likelihood. Raises InvalidArgument (NaN, sizes, duplicates) or NumericalError.")
      .def(
          "optimize_hyperparameters",
          [](Gp& gp, int restarts, int max_evaluations, std::uint64_t seed) {
            HyperOptOptions h;
            h.restarts = restarts;
            h.max_evaluations = max_evaluations;
            h.seed = seed;
            const HyperOptReport r = gp.optimizeHyperparameters(h);
            if (!r.usable()) raise(r.status, r.message);
            return py::dict("log_marginal_likelihood"_a = r.log_marginal_likelihood, "evaluations"_a = r.evaluations,
                            "status"_a = std::string(toString(r.status)), "seconds"_a = r.seconds);
          },
          "restarts"_a = 2, "max_evaluations"_a = 200, "seed"_a = 1,
          "Type-II maximum likelihood with NLopt L-BFGS from the current and `restarts` seeded starts.")
      .def(
          "predict",
          [](const Gp& gp, const Eigen::MatrixXd& Z) {
            Eigen::VectorXd mean, var;
            check(gp.predict(Z, &mean, &var));
            return py::make_tuple(mean, var);
          },
          "Z"_a, "Predictive mean and latent variance at the rows of Z (n, D), data units. Raises InvalidArgument for "
          "a non-finite row or the wrong number of columns.")
      .def(
          "mean_gradient",
          [](const Gp& gp, const Eigen::VectorXd& z) {
            if (z.size() != gp.inputDim()) raise(Status::kInvalidArgument, "mean_gradient: z has the wrong size");
            Eigen::VectorXd g(z.size());
            const double mu = gp.mean(z, g);
            return py::make_tuple(mu, g);
          },
          "z"_a, "(mean, d mean / d z) at one input z (D,). A non-finite z gives NaN and a NaN gradient.")
      .def_property_readonly("log_marginal_likelihood",
                             py::overload_cast<>(&Gp::logMarginalLikelihood, py::const_))
      .def_property_readonly("kernel", &Gp::kernel)
      .def_property_readonly("noise_sigma", &Gp::noiseSigma, "sigma_n in standardised units.")
      .def_property_readonly("noise_variance", &Gp::noiseVariance, "sigma_n^2 in data units.")
      .def_property_readonly("num_samples", &Gp::numSamples)
      .def_property_readonly("fitted", &Gp::fitted)
      .def(
          "save",
          [](const Gp& gp, const std::string& path, const std::vector<std::string>& input_names,
             const std::string& output_name) {
            ModelInfo info;
            info.input_names = input_names;
            info.output_name = output_name;
            check(saveModel(path, gp, info));
          },
          "path"_a, "input_names"_a = std::vector<std::string>(), "output_name"_a = "",
          "Writes a kinojgm model file (JSON).")
      .def_static(
          "load", [](const std::string& path) { return value(loadGaussianProcess<Kernel>(path)); }, "path"_a,
          "Reads a model file; raises IoError or ParseError.");
}

void bindGaussianProcesses(py::module_& m) {
  py::class_<RationalQuadraticKernel>(m, "RationalQuadraticKernel",
                                      "k(r) = sigma_f^2 (1 + r^2 / (2 alpha))^-alpha, ARD length scales (the paper's).")
      .def(py::init<int>(), "dim"_a = 1)
      .def(py::init([](double sf, const Eigen::VectorXd& l, double alpha) {
             if (!(sf > 0) || !(alpha > 0) || l.size() < 1 || !(l.array() > 0).all())
               raise(Status::kInvalidArgument, "RationalQuadraticKernel: sigma_f, length_scales, alpha must be > 0");
             return RationalQuadraticKernel(sf, l, alpha);
           }),
           "sigma_f"_a, "length_scales"_a, "alpha"_a)
      .def_property_readonly("sigma_f", &RationalQuadraticKernel::sigmaF)
      .def_property_readonly("length_scales", &RationalQuadraticKernel::lengthScales)
      .def_property_readonly("alpha", &RationalQuadraticKernel::alpha);
  py::class_<SquaredExponentialKernel>(m, "SquaredExponentialKernel", "k(r) = sigma_f^2 exp(-r^2 / 2), ARD length scales.")
      .def(py::init<int>(), "dim"_a = 1)
      .def(py::init([](double sf, const Eigen::VectorXd& l) {
             if (!(sf > 0) || l.size() < 1 || !(l.array() > 0).all())
               raise(Status::kInvalidArgument, "SquaredExponentialKernel: sigma_f and length_scales must be > 0");
             return SquaredExponentialKernel(sf, l);
           }),
           "sigma_f"_a, "length_scales"_a)
      .def_property_readonly("sigma_f", &SquaredExponentialKernel::sigmaF)
      .def_property_readonly("length_scales", &SquaredExponentialKernel::lengthScales);

  py::class_<GpOptions>(m, "GpOptions", "Options of an exact GaussianProcess.")
      .def(py::init<>())
      .def_readwrite("noise_sigma", &GpOptions::noise_sigma, "Initial sigma_n (standardised units).")
      .def_readwrite("standardize_inputs", &GpOptions::standardize_inputs)
      .def_readwrite("standardize_outputs", &GpOptions::standardize_outputs)
      .def_readwrite("allow_duplicate_inputs", &GpOptions::allow_duplicate_inputs)
      .def_readwrite("max_exact_samples", &GpOptions::max_exact_samples);

  bindGp<RationalQuadraticKernel>(m, "GaussianProcessRQ", "Exact GP with the rational-quadratic kernel.");
  bindGp<SquaredExponentialKernel>(m, "GaussianProcessSE", "Exact GP with the squared-exponential kernel.");

  py::class_<ResidualModelOptions>(m, "ResidualModelOptions", "Options of ResidualModel.fit().")
      .def(py::init<>())
      .def_readwrite("hyper_samples", &ResidualModelOptions::hyper_samples)
      .def_readwrite("seed", &ResidualModelOptions::seed)
      .def_property(
          "restarts", [](const ResidualModelOptions& o) { return o.hyper.restarts; },
          [](ResidualModelOptions& o, int r) { o.hyper.restarts = r; })
      .def_property(
          "max_evaluations", [](const ResidualModelOptions& o) { return o.hyper.max_evaluations; },
          [](ResidualModelOptions& o, int r) { o.hyper.max_evaluations = r; })
      .def_property(
          "num_inducing", [](const ResidualModelOptions& o) { return o.sparse.num_inducing; },
          [](ResidualModelOptions& o, int r) { o.sparse.num_inducing = r; });

  py::class_<ResidualModel>(m, "ResidualModel",
                            "Three sparse RQ GPs mapping velocity to the acceleration residual of the nominal model "
                            "(the GP of GP-MPC).")
      .def(py::init([](const ResidualModelOptions& o) {
             check(o.validate());
             return ResidualModel(o);
           }),
           "options"_a = ResidualModelOptions())
      .def(
          "fit",
          [](ResidualModel& rm, const Eigen::MatrixXd& X, const Eigen::MatrixXd& U, const Eigen::MatrixXd& X_next,
             double dt, const Vec3& e_f) {
            if (X.cols() != 13 || X_next.cols() != 13 || U.cols() != 4 || X.rows() != U.rows() ||
                X.rows() != X_next.rows())
              raise(Status::kInvalidArgument, "fit: X and X_next must be (n, 13), U (n, 4)");
            std::vector<Transition> log(static_cast<std::size_t>(X.rows()));
            for (Eigen::Index i = 0; i < X.rows(); ++i) {
              Transition& t = log[static_cast<std::size_t>(i)];
              t.x = X.row(i).transpose();
              t.u = U.row(i).transpose();
              t.x_next = X_next.row(i).transpose();
              t.dt = dt;
              t.e_f = e_f;
            }
            const ResidualFitReport r = rm.fit(log);
            if (!r.ok()) raise(r.status, r.message);
            return r.residual_rms;
          },
          "X"_a, "U"_a, "X_next"_a, "dt"_a, "e_f"_a = Vec3::Zero().eval(),
          "Fits to logged transitions: states X (n, 13), thrusts U (n, 4) [N], next states X_next (n, 13), step "
          "dt [s], the external force e_f [N] (world frame) the nominal model was given. Returns the RMS residual "
          "per axis [m/s^2].")
      .def("mean", [](const ResidualModel& rm, const State13& x) { return rm.mean(x); }, "x"_a,
           "Mean acceleration residual [m/s^2], world frame, at state x (13,).")
      .def("variance", &ResidualModel::variance, "x"_a, "Per-axis variance [m^2/s^4], world frame.")
      .def_property_readonly("fitted", &ResidualModel::fitted)
      .def("save", [](const ResidualModel& rm, const std::string& path) { check(saveModel(path, rm)); }, "path"_a)
      .def_static("load", [](const std::string& path) { return value(loadResidualModel(path)); }, "path"_a);
}


}  // namespace python
}  // namespace kinojgm
