"""Closed-loop simulation of the rack feeder: one Rust call per run.

>>> import rackfeeder as rf
>>> p = rf.Params.lab_rig()
>>> res = rf.simulate(rf.scenarios.paper(p), params=p)
>>> res.metrics["max_abs_e_y_motion"] < 1.5e-3
True

Metrics (metres, m/s), with e_y = y_Kd - y_K (55) and e_x = x_Kd - x_K (56);
*rest* is from 0.5 s after a move ends until the next starts (and before the
first move), *motion* is every other sample:

- ``max_abs_e_y_motion``, ``max_abs_e_y_rest``: max |e_y| in motion / at rest;
- ``max_abs_e_y_arrived``: max |e_y| at rest, excluding the last M*t_s before
  the next move (where a predictive controller already acts on it);
- ``max_abs_e_x``: max |e_x|; ``rms_e_y``: RMS of e_y in motion;
- ``residual_v_1``: max |v_1| at rest; ``max_abs_u_y``, ``max_abs_u_x``: peak commands.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from rackfeeder._rackfeeder import (
    Params,
    _controller_preset,
    _settings_schema,
    _shape_trajectory,
    _simulate,
)
from rackfeeder.results import SimResult
from rackfeeder.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]


#: The Rust schema: defaults, presets and choice spellings come from there.
_SCHEMA: dict[str, Any] = _settings_schema()
_C: dict[str, Any] = _SCHEMA["controller"]
_K: dict[str, Any] = _SCHEMA["kalman"]
_L: dict[str, Any] = _SCHEMA["lqr"]
_F: dict[str, Any] = _SCHEMA["flatness"]
_Q: dict[str, Any] = _SCHEMA["qp_mpc"]
_A: dict[str, Any] = _SCHEMA["adaptation"]
_D: dict[str, Any] = _SCHEMA["drive_lag"]
_P: dict[str, Any] = _SCHEMA["plant"]


@dataclass(frozen=True)
class KalmanTuning:
    """Noise levels of the Kalman observers (standard deviations, SI units).

    ``r_y_S``, ``r_v_1``, ``r_x_K`` [m]: the carriage position, gauge
    deflection and cage height measurements; ``q_y_S_ddot``, ``q_v_1_ddot``,
    ``q_x_K_ddot`` [m/s^2]: process noise on the accelerations;
    ``q_higher_modes`` [m/s^2] on the higher Ritz coordinates of the modal
    observer; ``q_d`` [m/s per sqrt(s)]: random walk of the input disturbance.
    Defaults: the rig's sensors (Rust ``rf_control::KalmanTuning``).
    """

    r_y_S: float = _K["r_y_S"]
    r_v_1: float = _K["r_v_1"]
    r_x_K: float = _K["r_x_K"]
    q_y_S_ddot: float = _K["q_y_S_ddot"]
    q_v_1_ddot: float = _K["q_v_1_ddot"]
    q_d: float = _K["q_d"]
    q_higher_modes: float = _K["q_higher_modes"]
    q_x_K_ddot: float = _K["q_x_K_ddot"]


@dataclass(frozen=True)
class LqrTuning:
    """Weights of the LQR with preview (``law="lqr_preview"``): the stage cost
    e' diag(q) e + r (v_S - u_d)^2 with e = x - x_d, x = (y_S, v_1, y_S', v_1').

    ``q_y_S``, ``q_v_1`` [1/m^2], ``q_y_S_dot``, ``q_v_1_dot`` [s^2/m^2], ``r``
    [s^2/m^2]; ``kappa_points`` of the uniform kappa grid the Riccati solution is
    computed on (Rust ``rf_control::LqrTuning``).
    """

    q_y_S: float = _L["q_y_S"]
    q_v_1: float = _L["q_v_1"]
    q_y_S_dot: float = _L["q_y_S_dot"]
    q_v_1_dot: float = _L["q_v_1_dot"]
    r: float = _L["r"]
    kappa_points: int = _L["kappa_points"]


@dataclass(frozen=True)
class FlatnessTuning:
    """Gains of the flatness-based 2-DOF law (``law="flatness"``):
    v_S = u_d + k_p e + k_i int(e) - k_v1 (v_1' - v_1d'), e = y_Sd - y_S.

    ``k_p`` [1/s], ``k_i`` [1/s^2] (0 = P only), ``k_v1`` [-] gauge damping on
    the first mode (0 = off) (Rust ``rf_control::FlatnessTuning``).
    """

    k_p: float = _F["k_p"]
    k_i: float = _F["k_i"]
    k_v1: float = _F["k_v1"]


@dataclass(frozen=True)
class QpMpcTuning:
    """The QP solver of the QP-MPC (``law="qp_mpc"``; Clarabel, interior point):
    ``tol_gap_abs``, ``tol_gap_rel`` duality-gap and ``tol_feas`` feasibility
    tolerances, ``max_iter`` the iteration cap (a solve that stops there uses its
    last iterate). The QP's cost weights are ``lqr``'s, its horizon ``horizon``
    (Rust ``qp_mpc::QpSettings``).
    """

    tol_gap_abs: float = _Q["tol_gap_abs"]
    tol_gap_rel: float = _Q["tol_gap_rel"]
    tol_feas: float = _Q["tol_feas"]
    max_iter: int = _Q["max_iter"]


@dataclass(frozen=True)
class AdaptationSettings:
    """Online adaptation of the controller's cage mass m_K (Rust
    ``rf_control::AdaptationSettings``; off by default).

    While ``enabled``, the measurements of each move (carriage position, gauge,
    cage height) give a least-squares estimate of m_K from the beam row of the
    model, applied 0.5 s after arrival when valid: at least ``min_samples``
    samples, ``min_excitation`` [m^2/s^3] of filtered carriage acceleration
    (integral of its square), a standard error below ``max_rel_std_error`` of
    the prior, within ``min_factor``..``max_factor`` times the nominal m_K; else the prior
    stays. ``filter_factor`` sets the low-pass corner (multiple of the nominal
    first mode at kappa = 0.5); ``prior_factor`` the m_K prior (times the
    nominal) until an estimate or a payload replaces it, which the model
    starts on; ``prior_weight`` the prior's weight (samples of
    a 1 m/s^2 acceleration), ``announced_weight_factor`` times more for m_K while
    it is a told payload (announced, or the design m_K with ``payload_known``,
    which also drops the ``prior_factor`` shift). With ``in_motion`` = n > 0 the estimate is also
    applied up to n times during a move: as soon as it becomes valid, then at
    least ``min_samples`` samples apart. With ``stiffness``
    the beam's Young's modulus E is estimated jointly (plausible within
    ``min_stiffness_factor``..``max_stiffness_factor`` times the nominal E;
    its prior weighs ``stiffness_prior_factor`` times as much as m_K's).
    Samples with the cage above ``max_kappa`` (height ratio) are not used.
    ``SimResult.m_K_model`` records the model's m_K.
    """

    enabled: bool = _A["enabled"]
    filter_factor: float = _A["filter_factor"]
    min_factor: float = _A["min_factor"]
    max_factor: float = _A["max_factor"]
    prior_factor: float = _A["prior_factor"]
    prior_weight: float = _A["prior_weight"]
    announced_weight_factor: float = _A["announced_weight_factor"]
    payload_known: bool = _A["payload_known"]
    max_rel_std_error: float = _A["max_rel_std_error"]
    min_samples: int = _A["min_samples"]
    min_excitation: float = _A["min_excitation"]
    in_motion: int = _A["in_motion"]
    stiffness: bool = _A["stiffness"]
    min_stiffness_factor: float = _A["min_stiffness_factor"]
    max_stiffness_factor: float = _A["max_stiffness_factor"]
    stiffness_prior_factor: float = _A["stiffness_prior_factor"]
    max_kappa: float = _A["max_kappa"]


@dataclass(frozen=True)
class DriveLagSettings:
    """Online estimate of the drive lags T_1y (9) and T_1x (14) (Rust
    ``rf_control::DriveLagSettings``; off by default).

    While ``enabled``, recursive least squares on the integrated lag equation
    (commanded minus measured position = T_1 times the measured velocity plus
    a constant, with forgetting factor ``forgetting`` per sample) estimates
    both lags from the commands and the measured positions; an estimate is
    applied to the controller's model once the plan has rested ``settle`` [s]
    if valid (at least ``min_samples`` samples and ``min_excitation`` [m^2/s]
    of velocity variation, a standard error below ``max_rel_std_error`` of the
    nominal lag, within ``min_factor``..``max_factor`` times it) and it
    differs from the lag in use by more than ``min_change`` of the nominal lag;
    an excited but invalid estimate brings back the nominal lag. ``carriage``
    / ``cage`` off: that lag (T_1y / T_1x) is estimated but stays nominal in
    the model. ``prior_weight`` [m^2/s] weighs the nominal lag as prior.
    ``SimResult.T_1y_model`` / ``T_1x_model`` record the model's lags.
    """

    enabled: bool = _D["enabled"]
    carriage: bool = _D["carriage"]
    cage: bool = _D["cage"]
    min_factor: float = _D["min_factor"]
    max_factor: float = _D["max_factor"]
    forgetting: float = _D["forgetting"]
    prior_weight: float = _D["prior_weight"]
    min_excitation: float = _D["min_excitation"]
    min_samples: int = _D["min_samples"]
    max_rel_std_error: float = _D["max_rel_std_error"]
    settle: float = _D["settle"]
    min_change: float = _D["min_change"]


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of the decentralised controller: the Rust ``ControllerConfig``
    (same keys as the daemon's ``[controller]`` table; validated in Rust).

    Start from a preset: ``ControllerConfig.paper()`` (the paper's controller,
    = the defaults: for the design plant with a measured state) or
    ``ControllerConfig.robust()`` (rig sensors on the truth plant), and change
    fields with ``dataclasses.replace``. Switching ``observer`` to a Kalman
    filter alone keeps the paper's M = 35, eta = 1 and m22 as printed, which
    oscillates or diverges on the truth plant with model error: use
    ``robust()`` there (docs/settings.md).

    ``ts`` [s] sampling time; ``horizon`` M [samples]; ``rest_horizon`` the
    MPC's horizon while the plan rests over the whole of M (0: M always;
    needs ``warm_start`` "reference"), ``rest_deflection`` [m] used then
    only for one horizon M from a cycle whose estimated |v_1| reaches it (0:
    whenever the plan rests); ``mu`` regularisation of
    (29); ``eta`` step width of (31); ``armijo`` backtracking on (22);
    ``iterations`` Gauss-Newton steps per sample; ``u_min``/``u_max`` [m/s] the
    bounds on v_S with ``bounds`` "penalty" ((40)-(41) with ``penalty_weight``,
    soft: the paper) or "active_set" (hard bounds, at most ``active_set_passes``
    active-set passes per step; needs mu > 0); ``law`` the horizontal
    law, "mpc" (the paper's MPC), "lqr_preview" (LQR gain plus preview of the
    reference, tuned by ``lqr``), "flatness" (feedforward u_d plus PI on the
    carriage and optional gauge damping, tuned by ``flatness``),
    "feedforward_only" (u_d alone) or "qp_mpc" (the tracking cost of ``lqr``
    over the whole horizon with the DARE terminal weight and the hard bounds
    ``|v_S| <= v_S_max`` on every input of the horizon, solved by Clarabel with
    ``qp_mpc``'s settings; ``scheduling`` picks measured or planned kappa),
    every law on the same estimate, model,
    reference and vertical channel; ``scheduling`` "frozen" (measured kappa over the horizon,
    the paper) or "planned"; ``discretization`` "euler" (42) or "zoh";
    ``warm_start`` "reference" (35) or "shift" (32); ``reference`` "paper"
    ((45)-(53)) or "blended" (at rest the prediction model's own response to
    u^(d) from the desired state, so nothing acts ahead of a move; the paper's
    target in motion, blended over the first horizon of each move);
    ``cage_inertia`` "paper" (m22 of eq. 5 as printed) or "energy" (the cage
    term from the kinetic energy, consistent with the truth plant);
    ``observer`` "state" (the full state is measured), "finite_difference"
    (measured positions and gauge, finite-difference velocities, no delay
    compensation), "kalman" (Kalman filter with input-disturbance state and
    delay compensation) or "kalman_modal" (the same on a three-mode beam
    model, handing the MPC only the first mode); ``delay_steps`` [samples] the
    delay the observers compensate (None = the plant's); ``kalman`` their
    noise levels; ``adaptation`` the online estimate of the cage mass
    (:class:`AdaptationSettings`, off by default); ``drive_lag`` the online
    estimate of the drive lags (:class:`DriveLagSettings`, off by default);
    ``shaper`` "none", "zv" or "zvd": input shaping in the planner, each move's y convolved with the
    shaper's impulses on the design model's first mode at the move's
    ``shaper_kappa`` ("start", "mean" or "end" height); the run then follows
    the shaped plan (its moves arrive later by the shaper's duration, the
    dwells kept) as the carriage's reference, u_d = y_d' + T_1y y_d'' and
    x_d = (y_d, 0, y_d', 0), and is scored against it; ``K_R`` [1/s] of (16);
    ``v_S_max``, ``v_K_max`` [m/s] the command limits.
    """

    ts: float = _C["ts"]
    horizon: int = _C["horizon"]
    rest_horizon: int = _C["rest_horizon"]
    rest_deflection: float = _C["rest_deflection"]
    mu: float = _C["mu"]
    eta: float = _C["eta"]
    armijo: bool = _C["armijo"]
    iterations: int = _C["iterations"]
    u_min: float | None = _C["u_min"]
    u_max: float | None = _C["u_max"]
    penalty_weight: float = _C["penalty_weight"]
    bounds: Literal["penalty", "active_set"] = _C["bounds"]
    active_set_passes: int = _C["active_set_passes"]
    law: Literal["mpc", "lqr_preview", "flatness", "feedforward_only", "qp_mpc"] = _C["law"]
    lqr: LqrTuning = field(default_factory=LqrTuning)
    flatness: FlatnessTuning = field(default_factory=FlatnessTuning)
    qp_mpc: QpMpcTuning = field(default_factory=QpMpcTuning)
    scheduling: Literal["frozen", "planned"] = _C["scheduling"]
    discretization: Literal["euler", "zoh"] = _C["discretization"]
    warm_start: Literal["reference", "shift"] = _C["warm_start"]
    reference: Literal["paper", "blended"] = _C["reference"]
    cage_inertia: Literal["paper", "energy"] = _C["cage_inertia"]
    observer: Literal["state", "finite_difference", "kalman", "kalman_modal"] = _C["observer"]
    delay_steps: int | None = _C["delay_steps"]
    kalman: KalmanTuning = field(default_factory=KalmanTuning)
    adaptation: AdaptationSettings = field(default_factory=AdaptationSettings)
    drive_lag: DriveLagSettings = field(default_factory=DriveLagSettings)
    shaper: Literal["none", "zv", "zvd"] = _C["shaper"]
    shaper_kappa: Literal["start", "mean", "end"] = _C["shaper_kappa"]
    K_R: float = _C["K_R"]
    v_S_max: float = _C["v_S_max"]
    v_K_max: float = _C["v_K_max"]

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ControllerConfig:
        """From a dict of fields (``kalman``, ``lqr``, ``flatness``, ``qp_mpc``,
        ``adaptation``, ``drive_lag`` dicts too), e.g. a preset's."""
        d = dict(d)
        subs = (
            ("kalman", KalmanTuning),
            ("lqr", LqrTuning),
            ("flatness", FlatnessTuning),
            ("qp_mpc", QpMpcTuning),
            ("adaptation", AdaptationSettings),
            ("drive_lag", DriveLagSettings),
        )
        for key, sub in subs:
            value = d.pop(key, None)
            if isinstance(value, dict):
                d[key] = sub(**value)
            elif value is not None:
                d[key] = value
        return cls(**d)

    @classmethod
    def preset(cls, name: Literal["paper", "robust"]) -> ControllerConfig:
        """The named preset's settings, as defined in Rust."""
        return cls.from_dict(_controller_preset(name))

    @classmethod
    def paper(cls) -> ControllerConfig:
        """The paper's controller (section 4.4): M = 35, mu = 1e-9, eta = 1, frozen
        kappa, Euler, the paper's reference, m22 as printed, the full state
        measured; for the design plant (the reproduction of the paper's figures)."""
        return cls.preset("paper")

    @classmethod
    def robust(cls) -> ControllerConfig:
        """Today's best setting for the rig's sensors on the truth plant: the
        three-mode Kalman observer with delay compensation, the energy-consistent
        model, the blended target, M = 50, eta = 0.5, mu = 1e-5 (bounded over the
        mismatch box m_K +-25 %, E +-5 %, T_1y +-10 %)."""
        return cls.preset("robust")


@dataclass(frozen=True)
class PlantConfig:
    """Settings of the simulated plant: the Rust ``PlantSettings`` (same keys as
    the daemon's ``[plant]`` table; validated in Rust).

    ``kind`` "design" (the design model, RK4 between samples) or "truth" (N =
    ``modes`` Ritz functions with the cage-motion coupling, rig sensors on
    positions and the foot strain gauge); ``substeps`` RK4 steps per sample
    of the design plant (the truth plant picks its own from its stability
    guard). ``noise`` switches on the rig's sensor noise and quantisation
    (positions sigma 5 um with 10 um steps, deflection sigma 20 um, velocities
    sigma 1 mm/s); ``sigma`` and ``quantum`` replace
    the six standard deviations / steps of [y_S, v_1, y_S', v_1', x_K, x_K']
    of the full-state path; ``delay_steps`` a measurement delay in samples;
    ``seed`` of the noise. ``disturbance_v_1`` [m] deflects the beam at rest at
    t = 0 and ``disturbance_t_on`` [s] switches the controller on later (Fig.
    8; ``float('inf')`` = never). ``payload_waypoint`` (1 = end of the first
    move) and ``payload_m_K`` [kg] change the plant's cage mass there;
    ``payload_scheduled`` updates the controller's model with it.
    """

    kind: Literal["design", "truth"] = _P["kind"]
    modes: int = _P["modes"]
    substeps: int = _P["substeps"]
    noise: bool = _P["noise"]
    sigma: tuple[float, float, float, float, float, float] | None = _P["sigma"]
    quantum: tuple[float, float, float, float, float, float] | None = _P["quantum"]
    delay_steps: int = _P["delay_steps"]
    seed: int = _P["seed"]
    disturbance_v_1: float | None = _P["disturbance_v_1"]
    disturbance_t_on: float | None = _P["disturbance_t_on"]
    payload_waypoint: int | None = _P["payload_waypoint"]
    payload_m_K: float | None = _P["payload_m_K"]
    payload_scheduled: bool = _P["payload_scheduled"]


def simulate(
    traj: Trajectory,
    params: Params | None = None,
    plant_params: Params | None = None,
    controller: ControllerConfig | None = None,
    plant: PlantConfig | None = None,
    seed: int | None = None,
) -> SimResult:
    """Runs the controller against the simulated plant over ``traj``.

    ``params`` are the controller's design parameters (default ``lab_rig``),
    ``plant_params`` the plant's own (model mismatch; default = ``params``).
    Deterministic for a given seed (``seed``, if given, replaces ``plant.seed``).
    """
    params = params if params is not None else Params.lab_rig()
    controller = controller if controller is not None else ControllerConfig()
    plant = plant if plant is not None else PlantConfig()
    if not isinstance(controller, ControllerConfig):
        raise TypeError("controller must be a rackfeeder.ControllerConfig")
    if not isinstance(plant, PlantConfig):
        raise TypeError("plant must be a rackfeeder.PlantConfig")
    if seed is not None:
        if not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {seed!r}")
        plant = dataclasses.replace(plant, seed=seed)
    raw = _simulate(
        traj,
        params,
        plant_params,
        dataclasses.asdict(controller),
        dataclasses.asdict(plant),
    )
    return SimResult._from_raw(raw)


def shaped_plan(
    traj: Trajectory, params: Params | None = None, controller: ControllerConfig | None = None
) -> Trajectory:
    """The trajectory :func:`simulate` follows with these settings: ``traj``
    itself, or with ``controller.shaper`` its plan input-shaped on the first
    mode of ``params``' design model (default ``lab_rig``): each move's y
    convolved with the shaper's impulses, arriving ``Move.added_time`` later."""
    params = params if params is not None else Params.lab_rig()
    controller = controller if controller is not None else ControllerConfig()
    return _shape_trajectory(traj, params, dataclasses.asdict(controller))
