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
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from rackfeeder._rackfeeder import Params, _simulate
from rackfeeder.results import SimResult
from rackfeeder.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of the decentralised controller (validated in Rust).

    ``horizon`` M [samples]; ``mu`` regularisation of (29); ``eta`` step width
    of (31); ``armijo`` backtracking on (22); ``iterations`` Gauss-Newton steps
    per sample; ``u_min``/``u_max`` [m/s] the penalty bounds (40)-(41) with
    ``penalty_weight``; ``mpc=False`` = feedforward only; ``scheduling``
    "frozen" (measured kappa over the horizon, the paper) or "planned";
    ``discretization`` "euler" (42) or "zoh"; ``warm_start`` "reference" (35)
    or "shift" (32); ``reference`` "paper" ((45)-(53)), "inverse" (the
    causal exact inverse, beyond the paper) or "anchored" (u_d of (48), and
    as terminal target the prediction model's response to u^(d) from the
    desired state at the horizon's start: the MPC corrects only the
    deviation from the desired state, so it does not act ahead of a move) or
    "blended" (the anchored target while the plan rests, the paper's in
    motion, blended over the first horizon of each move); ``K_R`` [1/s] of (16);
    ``v_max`` = (|v_S| limit, |v_K| limit) [m/s]; ``observer`` "state" (the
    full state is measured), "none" (measured positions and gauge,
    finite-difference velocities, no delay compensation) or "kalman" (Kalman
    filter with input-disturbance state and delay compensation) or
    "kalman_modal" (the same on a three-mode beam model, handing the MPC only
    the first mode: for plants whose higher modes the strain gauge sees);
    ``cage_inertia`` "paper" (m22 of eq. 5 as printed) or "energy" (the cage
    term from the kinetic energy, consistent with the truth plant).
    """

    horizon: int = 35
    mu: float = 1e-9
    eta: float = 1.0
    armijo: bool = False
    iterations: int = 1
    u_min: float | None = None
    u_max: float | None = None
    penalty_weight: float = 1.0
    mpc: bool = True
    scheduling: Literal["frozen", "planned"] = "frozen"
    discretization: Literal["euler", "zoh"] = "euler"
    warm_start: Literal["reference", "shift"] = "reference"
    reference: Literal["paper", "inverse", "anchored", "blended"] = "paper"
    K_R: float = 20.0
    v_max: tuple[float, float] = (3.0, 2.5)
    ts: float = 0.003
    observer: Literal["state", "none", "kalman", "kalman_modal"] = "state"
    cage_inertia: Literal["paper", "energy"] = "paper"


@dataclass(frozen=True)
class PlantConfig:
    """Settings of the simulated plant.

    ``kind`` "design" (the design model, RK4 between samples) or "truth" (N =
    ``modes`` Ritz functions with the cage-motion coupling, rig sensors on
    positions and the foot strain gauge). ``payload_waypoint`` (1 = end of the
    first move) and ``payload_m_K`` [kg] change the plant's cage mass there;
    ``payload_scheduled`` updates the controller's model with it.

    ``noise`` switches on the rig's sensor noise and quantisation (positions
    sigma 5 um with 10 um steps, deflection sigma 20 um, velocities sigma
    1 mm/s; override the six standard deviations of [y_S, v_1, y_S', v_1',
    x_K, x_K'] with ``sigma``); ``delay_steps`` a measurement delay in
    samples; ``disturbance_v_1`` [m] deflects the beam at rest at t = 0 and
    ``disturbance_t_on`` [s] switches the controller on later (Fig. 8;
    ``float('inf')`` = never).
    """

    kind: Literal["design", "truth"] = "design"
    modes: int = 3
    substeps: int = 4
    noise: bool = False
    delay_steps: int = 0
    disturbance_v_1: float | None = None
    disturbance_t_on: float | None = None
    sigma: tuple[float, float, float, float, float, float] | None = None
    payload_waypoint: int | None = None
    payload_m_K: float | None = None
    payload_scheduled: bool = True


def simulate(
    traj: Trajectory,
    params: Params | None = None,
    plant_params: Params | None = None,
    controller: ControllerConfig | None = None,
    plant: PlantConfig | None = None,
    seed: int = 0,
) -> SimResult:
    """Runs the controller against the simulated plant over ``traj``.

    ``params`` are the controller's design parameters (default ``lab_rig``),
    ``plant_params`` the plant's own (model mismatch; default = ``params``).
    Deterministic for a given ``seed``.
    """
    params = params if params is not None else Params.lab_rig()
    controller = controller if controller is not None else ControllerConfig()
    plant = plant if plant is not None else PlantConfig()
    if not isinstance(controller, ControllerConfig):
        raise TypeError("controller must be a rackfeeder.ControllerConfig")
    if not isinstance(plant, PlantConfig):
        raise TypeError("plant must be a rackfeeder.PlantConfig")
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    raw = _simulate(
        traj,
        params,
        plant_params,
        dataclasses.asdict(controller),
        dataclasses.asdict(plant),
        seed,
    )
    return SimResult._from_raw(raw)
