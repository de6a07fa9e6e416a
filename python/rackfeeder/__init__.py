"""rackfeeder: model predictive trajectory control for high-speed rack feeders.

The numerics live in the Rust core (``rackfeeder._rackfeeder``); this package
arranges them into a Python API for planning, simulation, identification and
test harnesses. SI units everywhere.
"""

from rackfeeder import model
from rackfeeder._rackfeeder import (
    TS_DEFAULT,
    ParameterError,
    Params,
    SolverError,
    __version__,
)

__all__ = [
    "TS_DEFAULT",
    "ParameterError",
    "Params",
    "SolverError",
    "__version__",
    "model",
]

# ---- trajectory (rf-traj) ----
from rackfeeder import scenarios, trajectory  # noqa: E402
from rackfeeder.trajectory import (  # noqa: E402
    Limits,
    Move,
    Trajectory,
    plan_moves,
    read_trajectory_csv,
    trajectory_from_csv_string,
)

__all__ += [
    "Limits",
    "Move",
    "Trajectory",
    "plan_moves",
    "read_trajectory_csv",
    "scenarios",
    "trajectory",
    "trajectory_from_csv_string",
]

# ---- plant (truth plant, sensors) ----
from rackfeeder._rackfeeder import Measurement, Plant  # noqa: E402
from rackfeeder.sensors import ChannelNoise, SensorConfig  # noqa: E402

__all__ += ["ChannelNoise", "Measurement", "Plant", "SensorConfig"]

# ---- closed loop (rf-control) ----
from rackfeeder.simulation import (  # noqa: E402
    AdaptationSettings,
    ControllerConfig,
    FlatnessTuning,
    KalmanTuning,
    LqrTuning,
    PlantConfig,
    QpMpcTuning,
    SimResult,
    shaped_plan,
    simulate,
)

__all__ += [
    "AdaptationSettings",
    "ControllerConfig",
    "FlatnessTuning",
    "KalmanTuning",
    "LqrTuning",
    "PlantConfig",
    "QpMpcTuning",
    "SimResult",
    "shaped_plan",
    "simulate",
]

# ---- identification ----
from rackfeeder import experiments, identify  # noqa: E402
from rackfeeder.identify import read_log  # noqa: E402

__all__ += ["experiments", "identify", "read_log"]

# ---- mpc (mpc-core) ----
from rackfeeder._rackfeeder import MpcInfo, TerminalMpc  # noqa: E402

__all__ += ["MpcInfo", "TerminalMpc"]

# ---- daemon telemetry (rackfeederd) ----
from rackfeeder import telemetry  # noqa: E402
from rackfeeder.telemetry import read_telemetry  # noqa: E402

__all__ += ["read_telemetry", "telemetry"]

# ---- the running daemon's control socket (transport orders) ----
from rackfeeder import daemon  # noqa: E402

__all__ += ["daemon"]

# ---- sweeps (many closed-loop runs) ----
from rackfeeder import results, sweep  # noqa: E402
from rackfeeder.results import Metrics, MoveMetrics  # noqa: E402

__all__ += ["Metrics", "MoveMetrics", "results", "sweep"]

# ---- robust tuning and the box study ----
from rackfeeder import tuning  # noqa: E402
from rackfeeder.tuning import tune  # noqa: E402

__all__ += ["tune", "tuning"]
