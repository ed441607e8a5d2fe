#!/usr/bin/env python3
"""plan_and_fly.py: kinojgm from Python, notebook style.

Builds a random forest, plans a route across it with Kino-JSS and with the Kino-RS
baseline, flies the Kino-JSS route with the nominal MPC on a "true" vehicle that
has drag the model lacks, fits the GP residual model to that flight, then flies
the whole closed loop (kinojgm.run_flight: depth camera, mapping, replanning,
estimator, MPC, in the simulator with wind noise) through the same forest, and plots
everything to a PNG with matplotlib (skipped, with a note, if matplotlib is missing).

    PYTHONPATH=build/python python3 examples/python/plan_and_fly.py [--seed S]
        [--obstacles N] [--wind X,Y,Z] [--preset kinojgm|wu2021|zhou_gpmpc]
        [--options FILE.yaml] [--out FILE.png]

(After `cmake --install`, no PYTHONPATH is needed; see README.md, "Python".)
"""

import argparse

import numpy as np

import kinojgm

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:  # the computations still run; only the PNG is skipped
    plt = None


def vec3(text):
    v = [float(x) for x in text.split(",")]
    if len(v) != 3:
        raise argparse.ArgumentTypeError("expected x,y,z")
    return np.array(v)


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--seed", type=int, default=1, help="forest seed (default 1)")
parser.add_argument("--obstacles", type=int, default=149, help="trunks (default 149)")
parser.add_argument("--wind", type=vec3, default=np.array([0.0, 1.0, 0.0]),
                    help="nominal wind as an acceleration [m/s^2] (default 0,1,0)")
parser.add_argument("--preset", default="kinojgm", choices=("kinojgm", "wu2021", "zhou_gpmpc"),
                    help="PipelineOptions preset of the closed-loop flight (default kinojgm)")
parser.add_argument("--options", help="PipelineOptions YAML for the closed-loop flight (overrides --preset)")
parser.add_argument("--out", default="plan_and_fly.png", help="PNG to write (default plan_and_fly.png)")
args = parser.parse_args()

# %% A forest and its known map -------------------------------------------------
start, goal = np.array([-17.0, -17.0, 1.5]), np.array([17.0, 17.0, 1.5])
fp = kinojgm.ForestParams()
fp.num_obstacles = args.obstacles
fp.seed = args.seed
fp.clear_zones = [start, goal]
world = kinojgm.make_random_forest(fp)

mp = kinojgm.VoxelMapParams()
mp.window_size = [40.0, 40.0, 5.5]
mp.z_min = -0.5
vmap = kinojgm.VoxelMap(mp)
vmap.load_world(world)

# %% Plan with both searchers (bounded by work, so the run is reproducible) -----
sp = kinojgm.SearchParams()
sp.time_budget = 0.0
sp.max_expansions = 50000
routes = {}
for name, cls in (("Kino-JSS", kinojgm.KinoJss), ("Kino-RS", kinojgm.KinoRs)):
    r = cls(vmap, sp).search(start, goal=goal, disturbance=args.wind)
    print(f"{name:8s} {r.status:10s} duration {r.route.duration:6.2f} s  control cost "
          f"{r.route.control_cost():7.2f}  expanded {r.stats['expanded']:6d}  {1e3 * r.stats['time_s']:7.1f} ms")
    routes[name] = r.route.sample(0.05) if r.ok else None
if routes["Kino-JSS"] is None:
    raise SystemExit("Kino-JSS found no route; try another --seed")

# %% Fly the Kino-JSS route with the nominal MPC --------------------------------
# The true vehicle has linear drag and the wind; the MPC knows the wind (as e_f)
# but not the drag: the GP learns what is left.
model = kinojgm.QuadrotorModel()
mass = kinojgm.QuadrotorParams().mass
mpc = kinojgm.Mpc()
N, dt = mpc.horizon, mpc.dt
ref = routes["Kino-JSS"]
T = len(ref["t"])
drag = 0.3  # [1/s]
x = kinojgm.QuadrotorModel.hover_state(start)
X, U, Xn, flown = [], [], [], []
for k in range(T):
    idx = np.minimum(np.arange(k, k + N + 1), T - 1)
    mpc.set_flat_reference(ref["p"][idx], ref["v"][idx], ref["a"][idx], np.zeros((N + 1, 3)), args.wind)
    u = mpc.step(x, mass * args.wind)["u0"]
    x_next = model.step(x, u, mass * args.wind, dt)
    x_next[3:6] -= dt * drag * x[3:6]
    X.append(x), U.append(u), Xn.append(x_next), flown.append(x[:3])
    x = x_next
flown = np.array(flown)
err = np.linalg.norm(flown - ref["p"], axis=1)
print(f"flight: {T * dt:.1f} s, tracking error mean {err.mean():.3f} m, max {err.max():.3f} m")

# %% Fit the GP residual model to the flight ------------------------------------
X, U, Xn = np.array(X), np.array(U), np.array(Xn)
opts = kinojgm.ResidualModelOptions()
opts.restarts = 0
residual = kinojgm.ResidualModel(opts)
rms = residual.fit(X, U, Xn, dt, e_f=mass * args.wind)  # the wind force the MPC was given
speeds = np.linspace(-3.0, 3.0, 61)
gp_mean = []
for s in speeds:
    xs = kinojgm.QuadrotorModel.hover_state()
    xs[3] = s
    gp_mean.append(residual.mean(xs)[0])
print(f"residual model: RMS residual per axis {np.array2string(rms, precision=3)} m/s^2")

# %% Fly the closed loop through the same forest --------------------------------
# FlightScenario's defaults are the start, goal and 40 x 40 m forest above; the
# pipeline sees the forest only through its depth camera. The GIL is released while
# it flies. The GP-MPC presets first fly a 20 s identification lemniscate.
scenario = kinojgm.FlightScenario.forest_scenario(args.obstacles, args.seed, args.wind)
options = (kinojgm.PipelineOptions.load_yaml(args.options) if args.options
           else kinojgm.PipelineOptions.preset(args.preset))
flight = kinojgm.run_flight(scenario, options)
log = flight.log
e_f_err = np.linalg.norm(log["e_f_est"] - log["e_f_true"], axis=1)
print(f"closed loop ({args.options or args.preset}): {flight.reason} after {flight.flight_time:.2f} s, "
      f"path {flight.path_length:.1f} m, min clearance {flight.min_clearance:.2f} m, {flight.replans} replans, "
      f"tracking RMSE {flight.error_rmse:.3f} m, e_f RMSE {flight.e_f_rmse:.3f} m/s^2")

# %% Plot -----------------------------------------------------------------------
if plt is None:
    print(f"matplotlib is not installed: not writing {args.out} (pip install matplotlib)")
    raise SystemExit(0)
fig, ((ax0, ax1), (ax2, ax3)) = plt.subplots(2, 2, figsize=(12, 11))
for c in world.cylinders:
    ax0.add_patch(plt.Circle((c[0], c[1]), c[2], color="0.6"))
for name, style in (("Kino-JSS", "C0-"), ("Kino-RS", "C1--")):
    if routes[name] is not None:
        ax0.plot(routes[name]["p"][:, 0], routes[name]["p"][:, 1], style, label=name)
ax0.plot(flown[:, 0], flown[:, 1], "C2:", label="flown (NMPC)")
ax0.plot(*start[:2], "ko"), ax0.plot(*goal[:2], "k*")
ax0.set_aspect("equal"), ax0.set_xlim(-20, 20), ax0.set_ylim(-20, 20)
ax0.set_xlabel("x [m]"), ax0.set_ylabel("y [m]"), ax0.legend(loc="upper left")
ax0.set_title(f"{args.obstacles} trunks, seed {args.seed}, wind {args.wind.tolist()} m/s$^2$")
ax1.plot(speeds, gp_mean, "C0-", label="GP mean, body x")
ax1.plot(speeds, -drag * speeds, "k--", label=f"true drag residual (-{drag} v)")
ax1.set_xlabel("v_x [m/s] (level, at rest otherwise)"), ax1.set_ylabel("residual acceleration [m/s$^2$]")
ax1.legend(), ax1.set_title("GP residual model fitted to the flight")
for c in world.cylinders:
    ax2.add_patch(plt.Circle((c[0], c[1]), c[2], color="0.6"))
ax2.plot(log["p_ref"][:, 0], log["p_ref"][:, 1], "C1-", lw=0.8, label="reference (replanned)")
ax2.plot(log["p"][:, 0], log["p"][:, 1], "C0-", label="flown")
replans = log["replanned"]
ax2.plot(log["p"][replans, 0], log["p"][replans, 1], "C3.", ms=4, label="replans")
ax2.plot(*start[:2], "ko"), ax2.plot(*goal[:2], "k*")
ax2.set_aspect("equal"), ax2.set_xlim(-20, 20), ax2.set_ylim(-20, 20)
ax2.set_xlabel("x [m]"), ax2.set_ylabel("y [m]"), ax2.legend(loc="upper left")
ax2.set_title(f"closed loop ({args.options or args.preset}): {flight.reason}, {flight.flight_time:.1f} s")
for k, axis in enumerate("xyz"):
    ax3.plot(log["t"], log["e_f_true"][:, k], f"C{k}-", lw=0.6, alpha=0.6, label=f"e_f {axis} true")
    ax3.plot(log["t"], log["e_f_est"][:, k], f"C{k}-", lw=1.5, label=f"e_f {axis} estimated")
ax3.plot(log["t"], e_f_err, "k:", label="|estimated - true|")
ax3.set_xlabel("t [s]"), ax3.set_ylabel("e_f [m/s$^2$]"), ax3.legend(ncol=2, fontsize=8)
ax3.set_title(f"disturbance estimate, RMSE {flight.e_f_rmse:.2f} m/s$^2$")
fig.tight_layout()
fig.savefig(args.out, dpi=90)
print(f"wrote {args.out}")
