"""kinojgm from Python: quadrotor route search, GP residual models, MPC and the
closed-loop flight simulator (``run_flight(FlightScenario, PipelineOptions)``).

The C++ library does the work; this package exposes it with numpy arrays in and
out and SI units (m, s, N, rad; world frame ENU, z up; quaternions (w, x, y, z)).

Errors. A C++ Status becomes a Python exception only at the binding boundary.
``kinojgm.Error`` (a RuntimeError) is the base class; each status has a subclass
named after it, whose message is the C++ message:

    NoPath, Timeout, StartInCollision, GoalInCollision, OutOfBounds,
    InvalidArgument (also a ValueError), Infeasible, NotConverged,
    MaxIterations, NumericalError, IoError (also an OSError), ParseError

Calls whose C++ counterpart returns a Check or Result raise on failure
(constructors with invalid options, fit, predict, save/load, set_reference,
run_flight, PipelineOptions.preset / load_yaml / save_yaml...).
Searches and MPC steps return their result whatever the algorithm's outcome
(``result.status``, ``result.ok``; a SearchResult or GridPath also has
``raise_for_status()``) and raise only ``InvalidArgument``, for input they cannot
use (NaN, wrong sizes).
"""

from ._kinojgm import *  # noqa: F401,F403
from ._kinojgm import __version__, Error  # noqa: F401

STATUS_ERRORS = (
    "NoPath", "Timeout", "StartInCollision", "GoalInCollision", "OutOfBounds",
    "InvalidArgument", "Infeasible", "NotConverged", "MaxIterations",
    "NumericalError", "IoError", "ParseError",
)
"""Names of the Error subclasses, one per kinojgm Status other than Ok."""
