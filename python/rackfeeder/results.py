"""The result of a closed-loop run: signals, run metrics and per-move metrics.

The metrics are computed once, in Rust (``rf_control::metrics``); this module
only gives them types. With e_y = y_Kd - y_K (55) and e_x = x_Kd - x_K (56),
*rest* is from 0.5 s after a move ends until the next starts (and before the
first move), *motion* is every other sample.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    import pandas
    from matplotlib.figure import Figure

FloatArray = npt.NDArray[np.float64]


class _Figures:
    """Read-only mapping access ``m["name"]``, ``dict(m)``, ``m.keys()`` to a figures dataclass."""

    def __getitem__(self, name: str) -> float:
        if name not in self.keys():
            raise KeyError(name)
        return float(getattr(self, name))

    def keys(self) -> list[str]:
        return [f.name for f in dataclasses.fields(self)]  # type: ignore[arg-type]

    def items(self) -> list[tuple[str, float]]:
        return [(k, self[k]) for k in self.keys()]

    def __iter__(self) -> Iterator[str]:
        return iter(self.keys())

    def __len__(self) -> int:
        return len(self.keys())


@dataclass(frozen=True)
class Metrics(_Figures):
    """The figures of a run (``rf_control::metrics::Metrics``).

    - ``max_abs_e_y_motion``, ``max_abs_e_y_rest`` [m]: max |e_y| in motion / at rest;
    - ``max_abs_e_y_arrived`` [m]: max |e_y| at rest, excluding the last M t_s
      before the next move (where a predictive controller already acts on it);
    - ``max_abs_e_x`` [m]: max |e_x| over the run;
    - ``rms_e_y`` [m]: RMS of e_y in motion (over all samples if nothing moves);
    - ``residual_v_1`` [m]: max |v_1| at rest (oscillation left after arrival);
    - ``max_abs_u_y``, ``max_abs_u_x`` [m/s]: peak velocity commands.

    ``m["max_abs_e_y_motion"]`` and ``dict(m)`` work as for a dict.
    """

    max_abs_e_y_motion: float
    max_abs_e_y_rest: float
    max_abs_e_y_arrived: float
    max_abs_e_x: float
    rms_e_y: float
    residual_v_1: float
    max_abs_u_y: float
    max_abs_u_x: float


@dataclass(frozen=True)
class MoveMetrics(_Figures):
    """The figures of one move of the plan (``rf_control::metrics::MoveMetrics``).

    The move's segment runs from its start to the start of the next move (or
    the end of the run); zero moves (equal waypoints) have no entry.

    - ``index``: position of the move in ``traj.moves``;
    - ``t_start``, ``t_end``, ``duration`` [s]: the planned move (``duration`` is
      the move time from start to arrival, an input shaper's added time included);
    - ``added_time`` [s]: the time an input shaper added to the move (0 unshaped);
    - ``max_abs_e_y``, ``rms_e_y`` [m]: max and RMS |e_y| during the move;
    - ``max_abs_e_y_rest`` [m]: max |e_y| at rest after it, from 0.5 s after
      arrival until the next move starts;
    - ``residual_v_1`` [m]: max |v_1| in the same window;
    - ``max_abs_e_x`` [m], ``max_abs_u_y``, ``max_abs_u_x`` [m/s]: over the segment;
    - ``settling_time`` [s]: time after arrival from which |e_y| < 0.1 mm until
      M t_s before the next move (or the end of the run); 0 if settled on
      arrival, ``inf`` if it does not settle in that window.
    """

    index: int
    t_start: float
    t_end: float
    duration: float
    added_time: float
    max_abs_e_y: float
    rms_e_y: float
    max_abs_e_y_rest: float
    residual_v_1: float
    max_abs_e_x: float
    max_abs_u_y: float
    max_abs_u_x: float
    settling_time: float


def _pandas(what: str) -> Any:
    """The pandas module, or an ImportError saying that ``what`` needs it."""
    try:
        import pandas
    except ImportError as e:
        raise ImportError(
            f"{what} needs pandas, which rackfeeder does not install: pip install pandas"
        ) from e
    return pandas


_SIGNALS = (
    "t",
    "y_K",
    "y_Kd",
    "x_K",
    "x_Kd",
    "y_S",
    "v_1",
    "v_1d",
    "y_K_dot",
    "x_K_dot",
    "u_y",
    "u_x",
    "u_d",
    "cycle_time",
)


@dataclass(frozen=True)
class SimResult:
    """Signals of a run, one entry per sample (SI units), and its metrics.

    ``t`` [s]; positions ``y_K``, ``y_Kd``, ``x_K``, ``x_Kd``, ``y_S`` and the
    tip deflection ``v_1``, ``v_1d`` [m]; velocities ``y_K_dot``, ``x_K_dot``
    and commands ``u_y`` (v_S), ``u_x`` (v_K), ``u_d`` [m/s]; ``cycle_time``
    [s] the compute time per cycle (0 while off), timed in Rust, the sum of
    ``estimator_time`` (the observer) and ``controller_time`` (the horizontal
    law and the vertical channel) [s]; ``saturated``
    the number of limited cycles; ``metrics`` the run's :class:`Metrics`,
    ``moves`` one :class:`MoveMetrics` per move; ``m_K_model`` [kg] the cage
    mass of the controller's design model per sample (payload scheduling,
    online adaptation); ``T_1y_model``, ``T_1x_model`` [s] its drive lags per
    sample (online drive-lag estimate); ``E_model`` [Pa] its Young's modulus
    per sample (online stiffness estimate).
    """

    t: FloatArray
    y_K: FloatArray
    y_Kd: FloatArray
    x_K: FloatArray
    x_Kd: FloatArray
    y_S: FloatArray
    v_1: FloatArray
    v_1d: FloatArray
    y_K_dot: FloatArray
    x_K_dot: FloatArray
    u_y: FloatArray
    u_x: FloatArray
    u_d: FloatArray
    cycle_time: FloatArray
    saturated: int
    metrics: Metrics
    moves: tuple[MoveMetrics, ...] = ()
    m_K_model: FloatArray | None = None
    T_1y_model: FloatArray | None = None
    T_1x_model: FloatArray | None = None
    E_model: FloatArray | None = None
    estimator_time: FloatArray | None = None
    controller_time: FloatArray | None = None

    @classmethod
    def _from_raw(cls, raw: Mapping[str, Any]) -> SimResult:
        """From the dict the extension returns."""
        kw = dict(raw)
        kw["metrics"] = Metrics(**kw["metrics"])
        kw["moves"] = tuple(MoveMetrics(**m) for m in kw["moves"])
        return cls(**kw)

    @property
    def e_y(self) -> FloatArray:
        """Horizontal tracking error e_y = y_Kd - y_K (55) [m]."""
        return self.y_Kd - self.y_K

    @property
    def e_x(self) -> FloatArray:
        """Vertical tracking error e_x = x_Kd - x_K (56) [m]."""
        return self.x_Kd - self.x_K

    def cycle_time_percentiles(
        self, part: Literal["cycle", "estimator", "controller"] = "cycle"
    ) -> dict[str, float]:
        """Compute time per cycle [s] of the whole cycle or one ``part``: p50,
        p99, max (cycles with control on)."""
        times = {
            "cycle": self.cycle_time,
            "estimator": self.estimator_time,
            "controller": self.controller_time,
        }[part]
        if times is None:
            raise ValueError(f"this result has no {part} times")
        c = times[self.cycle_time > 0]
        if c.size == 0:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0}
        return {
            "p50": float(np.percentile(c, 50)),
            "p99": float(np.percentile(c, 99)),
            "max": float(c.max()),
        }

    def to_pandas(self) -> pandas.DataFrame:
        """The signals and e_y, e_x as a ``pandas.DataFrame`` indexed by ``t`` [s].

        Needs pandas (not a dependency of rackfeeder).
        """
        pd = _pandas("SimResult.to_pandas()")
        cols = {k: getattr(self, k) for k in _SIGNALS if k != "t"}
        cols["e_y"] = self.e_y
        cols["e_x"] = self.e_x
        return pd.DataFrame(cols, index=pd.Index(self.t, name="t"))

    def moves_to_pandas(self) -> pandas.DataFrame:
        """The per-move metrics as a ``pandas.DataFrame``, one row per move."""
        pd = _pandas("SimResult.moves_to_pandas()")
        return pd.DataFrame([dataclasses.asdict(m) for m in self.moves])

    def plot(self, fig: Figure | None = None) -> Figure:
        """Positions, tracking errors, tip deflection and commands over t (matplotlib).

        Draws into ``fig`` (a new figure if ``None``) and returns it; the
        moves are shaded.
        """
        import matplotlib.pyplot as plt

        fig = fig if fig is not None else plt.figure(figsize=(10, 7))
        ax = fig.subplots(4, 1, sharex=True)
        ax[0].plot(self.t, self.y_Kd, "k--", lw=0.8, label="$y_{Kd}$")
        ax[0].plot(self.t, self.y_K, label="$y_K$")
        ax[0].plot(self.t, self.x_Kd, "k:", lw=0.8, label="$x_{Kd}$")
        ax[0].plot(self.t, self.x_K, label="$x_K$")
        ax[0].set_ylabel("position [m]")
        ax[1].plot(self.t, 1e3 * self.e_y, label="$e_y$")
        ax[1].plot(self.t, 1e3 * self.e_x, label="$e_x$")
        ax[1].set_ylabel("error [mm]")
        ax[2].plot(self.t, 1e3 * self.v_1, label="$v_1$")
        ax[2].plot(self.t, 1e3 * self.v_1d, "k--", lw=0.8, label="$v_{1d}$")
        ax[2].set_ylabel("tip deflection [mm]")
        ax[3].plot(self.t, self.u_y, label="$v_S$")
        ax[3].plot(self.t, self.u_x, label="$v_K$")
        ax[3].set_ylabel("command [m/s]")
        ax[3].set_xlabel("t [s]")
        for a in ax:
            for m in self.moves:
                a.axvspan(m.t_start, m.t_end, color="0.9", zorder=0)
            a.grid(True, alpha=0.3)
            a.legend(loc="upper right", fontsize="small")
        return fig
