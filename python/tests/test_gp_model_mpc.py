"""GP, model and MPC from Python agree with the C++ results on the same inputs;
the GP also against scikit-learn when it is installed."""

import math

import numpy as np
import pytest

import kinojgm
import scenario


def fitted_rq(gp_data):
    X, y, _ = gp_data
    gp = kinojgm.GaussianProcessRQ(kinojgm.RationalQuadraticKernel(2))
    gp.fit(X, y)
    gp.optimize_hyperparameters(restarts=1, max_evaluations=100, seed=1)
    return gp


def cpp_inputs(reference):
    d = reference["gp_data"]
    return np.array(d["X"]), np.array(d["y"]), np.array(d["Z"])


def test_rq_fit_optimise_predict_match_cpp(reference):
    gp_data = cpp_inputs(reference)
    _, _, Z = gp_data
    gp = fitted_rq(gp_data)
    ref = reference["gp_rq"]
    assert gp.log_marginal_likelihood == ref["lml"]
    mean, var = gp.predict(Z)
    np.testing.assert_array_equal(mean, ref["mean"])
    np.testing.assert_array_equal(var, ref["variance"])
    m0, g0 = gp.mean_gradient(Z[0])
    assert m0 == ref["mean0"]
    np.testing.assert_array_equal(g0, ref["grad0"])
    assert gp.kernel.sigma_f == ref["sigma_f"] and gp.kernel.alpha == ref["alpha"]


def test_mean_gradient_agrees_with_finite_differences(gp_data):
    gp = fitted_rq(gp_data)
    z = np.array([0.4, -0.2])
    _, g = gp.mean_gradient(z)
    h = 1e-4
    fd = [(gp.mean_gradient(z + h * e)[0] - gp.mean_gradient(z - h * e)[0]) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7)


def test_se_with_fixed_hyperparameters_matches_cpp(reference):
    X, y, Z = cpp_inputs(reference)
    gp = kinojgm.GaussianProcessSE(kinojgm.SquaredExponentialKernel(1.0, [1.0, 2.0]))
    gp.fit(X, y)
    mean, var = gp.predict(Z)
    np.testing.assert_array_equal(mean, reference["gp_se_fixed"]["mean"])
    np.testing.assert_array_equal(var, reference["gp_se_fixed"]["variance"])


def test_se_agrees_with_scikit_learn_on_raw_data(gp_data):
    sklearn = pytest.importorskip("sklearn.gaussian_process")
    kernels = pytest.importorskip("sklearn.gaussian_process.kernels")
    X, y, Z = gp_data
    opt = kinojgm.GpOptions()
    opt.standardize_inputs = opt.standardize_outputs = False
    opt.noise_sigma = 0.1
    gp = kinojgm.GaussianProcessSE(kinojgm.SquaredExponentialKernel(1.3, [0.8, 1.7]), opt)
    gp.fit(X, y)
    mean, var = gp.predict(Z)
    k = kernels.ConstantKernel(1.3 ** 2, "fixed") * kernels.RBF([0.8, 1.7], "fixed")
    sk = sklearn.GaussianProcessRegressor(k, alpha=0.1 ** 2, optimizer=None).fit(X, y)
    sk_mean, sk_std = sk.predict(Z, return_std=True)
    np.testing.assert_allclose(mean, sk_mean, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(var, sk_std ** 2, rtol=1e-6, atol=1e-10)


def test_save_and_load_round_trip_exactly(gp_data, tmp_path):
    _, _, Z = gp_data
    gp = fitted_rq(gp_data)
    path = str(tmp_path / "model.json")
    gp.save(path, input_names=["x0", "x1"], output_name="y")
    back = kinojgm.GaussianProcessRQ.load(path)
    np.testing.assert_array_equal(back.predict(Z)[0], gp.predict(Z)[0])
    with pytest.raises(kinojgm.IoError):
        kinojgm.GaussianProcessRQ.load(str(tmp_path / "missing.json"))
    (tmp_path / "bad.json").write_text('{"format": "kinojgm-gp", "version": 1,')
    with pytest.raises(kinojgm.ParseError, match="line 1"):
        kinojgm.GaussianProcessRQ.load(str(tmp_path / "bad.json"))
    with pytest.raises(kinojgm.ParseError):
        kinojgm.GaussianProcessSE.load(path)  # the wrong kernel


def test_bad_gp_input_raises_and_nan_queries_do_not_crash(gp_data):
    X, y, Z = gp_data
    gp = kinojgm.GaussianProcessRQ(kinojgm.RationalQuadraticKernel(2))
    bad = y.copy()
    bad[3] = math.nan
    with pytest.raises(kinojgm.InvalidArgument):
        gp.fit(X, bad)
    with pytest.raises(kinojgm.InvalidArgument):
        gp.fit(X, y[:-1])
    gp.fit(X, y)
    with pytest.raises(kinojgm.InvalidArgument, match="NaN"):
        gp.predict(np.array([[math.nan, 0.0]]))
    m, g = gp.mean_gradient(np.array([math.nan, 0.0]))  # documented: NaN in, NaN out
    assert math.isnan(m) and np.isnan(g).all()
    with pytest.raises(kinojgm.InvalidArgument):
        gp.predict(np.zeros((2, 3)))
    with pytest.raises(kinojgm.InvalidArgument):
        kinojgm.RationalQuadraticKernel(-1.0, [1.0, 1.0], 1.0)


def test_model_step_matches_cpp(reference):
    model = kinojgm.QuadrotorModel()
    u = model.hover_input()
    u[0] += 0.3
    x1 = model.step(kinojgm.QuadrotorModel.hover_state([1.0, 2.0, 3.0]), u, [0.1, 0.0, 0.0], 0.05)
    np.testing.assert_array_equal(x1, reference["model_step"])


def test_mpc_steps_match_cpp(reference):
    mpc = kinojgm.Mpc()
    mpc.set_reference(scenario.hover_reference(mpc.horizon))
    u0 = [mpc.step(scenario.mpc_start())["u0"] for _ in range(3)]
    np.testing.assert_array_equal(np.concatenate(u0), reference["mpc_u0"])


def test_mpc_solution_arrays_and_polytopes():
    mpc = kinojgm.Mpc()
    N = mpc.horizon
    mpc.set_reference(scenario.hover_reference(N))
    A = np.vstack([np.eye(3), -np.eye(3)])
    b = np.array([1.0, 1.0, 2.0, 1.0, 1.0, 0.0])
    for k in range(1, N + 1):
        mpc.set_polytope(k, A, b)
    s = mpc.step(scenario.mpc_start())
    assert s["x"].shape == (N + 1, 13) and s["u"].shape == (N, 4) and s["u0"].shape == (4,)
    assert s["ok"], s["message"]
    with pytest.raises(kinojgm.InvalidArgument):
        mpc.set_reference(np.zeros((N, 3)))  # one point short
    with pytest.raises(kinojgm.InvalidArgument):
        mpc.set_polytope(0, A, b)
    with pytest.raises(kinojgm.InvalidArgument):
        mpc.step(np.full(13, math.nan))
    opts = kinojgm.MpcOptions()
    opts.horizon = -1
    with pytest.raises(kinojgm.InvalidArgument):
        kinojgm.Mpc(opts)


def test_gp_mpc_with_a_residual_model_fitted_from_python(tmp_path):
    model = kinojgm.QuadrotorModel()
    rng = np.random.default_rng(4)
    X, U, Xn = [], [], []
    for _ in range(80):
        x = kinojgm.QuadrotorModel.hover_state()
        x[3:6] = rng.uniform(-3, 3, 3)
        u = model.hover_input()
        xn = model.step(x, u, dt=0.02)
        xn[3:6] -= 0.02 * 0.3 * x[3:6]  # linear drag the nominal model lacks
        X.append(x), U.append(u), Xn.append(xn)
    opts = kinojgm.ResidualModelOptions()
    opts.restarts = 0
    opts.max_evaluations = 30
    opts.num_inducing = 10
    rm = kinojgm.ResidualModel(opts)
    rms = rm.fit(np.array(X), np.array(U), np.array(Xn), 0.02)
    assert rms.shape == (3,)
    x = kinojgm.QuadrotorModel.hover_state()
    x[3:6] = [1.0, 0.0, 0.0]
    assert rm.mean(x)[0] == pytest.approx(-0.3, abs=0.05)
    path = str(tmp_path / "residual.json")
    rm.save(path)
    np.testing.assert_array_equal(kinojgm.ResidualModel.load(path).mean(x), rm.mean(x))
    mpc = kinojgm.GpMpc(rm)
    mpc.set_reference(scenario.hover_reference(mpc.horizon))
    assert mpc.step(scenario.mpc_start())["ok"]
    with pytest.raises(kinojgm.InvalidArgument):
        kinojgm.GpMpc(kinojgm.ResidualModel())
