"""The rows of ``compare --peers`` and what each is tuned over: the mismatch
box, the simulated plant, the laws (:data:`LAWS`), their knobs (:data:`SPACES`)
and the candidates the tuner draws from them."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Literal, cast

import numpy as np

import rackfeeder as rf

#: The mismatch box of the comparison: plant parameter factors of ``lab_rig``.
BOX: dict[str, tuple[float, float]] = {"m_K": (0.75, 1.25), "E": (0.95, 1.05), "T_1y": (0.9, 1.1)}
#: The simulated plant: truth model, rig sensor noise, one sample of delay.
PLANT = rf.PlantConfig(kind="truth", modes=3, noise=True, delay_steps=1)

Law = Literal["mpc", "lqr_preview", "flatness", "feedforward_only", "qp_mpc"]

#: A knob: (section or "" for a top-level key, field, low, high, log-uniform?, integer?).
Knob = tuple[str, str, float, float, bool, bool]

#: The knobs each law is tuned over (the same tuner and budget for every law).
SPACES: dict[str, list[Knob]] = {
    "mpc": [
        ("", "horizon", 25, 60, False, True),
        ("", "eta", 0.1, 1.0, False, False),
        ("", "mu", 1e-8, 1e-4, True, False),
    ],
    "lqr_preview": [
        ("lqr", "q_y_S", 1e4, 1e8, True, False),
        ("lqr", "q_v_1", 1e4, 1e9, True, False),
        ("lqr", "q_y_S_dot", 1e1, 1e5, True, False),
        ("lqr", "q_v_1_dot", 1e1, 1e5, True, False),
        ("lqr", "r", 1e0, 1e4, True, False),
    ],
    "flatness": [
        ("flatness", "k_p", 2.0, 40.0, True, False),
        ("flatness", "k_i", 0.0, 60.0, False, False),
        ("flatness", "k_v1", 0.0, 2.0, False, False),
    ],
    "feedforward_only": [],
}
#: Our MPC with hard bounds (active-set passes in the N x N system) at the
#: carriage limit: a row of its own, tuned over the MPC's knobs.
SPACES["mpc_active_set"] = SPACES["mpc"]
#: QP-MPC (hard bounds |v_S| <= v_S_max over the horizon, Clarabel): the LQR's
#: weights and the horizon.
SPACES["qp_mpc"] = [("", "horizon", 25, 60, False, True), *SPACES["lqr_preview"]]
#: Input shaping as industry does it: the plan ZVD-shaped on the design
#: model's first mode at the move's end height, taken as the carriage's
#: reference with the drive-lag feedforward (v = y' + T_1y y''), and a PI
#: position loop on the (delay-compensated) carriage position; no gauge.
SPACES["zvd"] = SPACES["flatness"][:2]


#: The rows of the default comparison, in table order.
LAWS: tuple[str, ...] = ("mpc", "lqr_preview", "qp_mpc", "flatness", "zvd", "feedforward_only")


def _draw(
    base: rf.ControllerConfig, knobs: Sequence[Knob], rng: np.random.Generator
) -> rf.ControllerConfig:
    changes: dict[str, Any] = {}
    subs: dict[str, dict[str, Any]] = {}
    for section, name, lo, hi, log, integer in knobs:
        u = rng.uniform()
        v = (
            math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
            if log
            else lo + u * (hi - lo)
        )
        value: Any = int(round(v)) if integer else float(v)
        if section:
            subs.setdefault(section, {})[name] = value
        else:
            changes[name] = value
    for section, values in subs.items():
        changes[section] = dataclasses.replace(getattr(base, section), **values)
    return dataclasses.replace(base, **changes)


#: The "weak observer" ablation: the one-mode Kalman filter (disturbance state
#: and delay compensation, but the gauge read as mode 1 alone).
WEAK_OBSERVER: Literal["kalman"] = "kalman"


def base_config(
    law: str, v_S_max: float | None = None, weak_observer: bool = False
) -> rf.ControllerConfig:
    """The robust preset with ``law``; with ``v_S_max`` the carriage limit
    lowered for every law, and for the MPC also its penalty bounds (40)-(41);
    ``weak_observer`` swaps in :data:`WEAK_OBSERVER` for every law (an ablation).
    ``"mpc_active_set"`` is the MPC with hard bounds at the carriage limit;
    ``"zvd"`` the flatness law's PI on the ZVD-shaped carriage plan."""
    if law == "zvd":
        pi = base_config("flatness", v_S_max, weak_observer)
        return dataclasses.replace(pi, shaper="zvd", shaper_kappa="end")
    if law == "mpc_active_set":
        mpc = base_config("mpc", v_S_max, weak_observer)
        return dataclasses.replace(mpc, bounds="active_set", u_min=-mpc.v_S_max, u_max=mpc.v_S_max)
    base = dataclasses.replace(rf.ControllerConfig.robust(), law=cast(Law, law))
    if weak_observer:
        base = dataclasses.replace(base, observer=WEAK_OBSERVER)
    if v_S_max is None:
        return base
    base = dataclasses.replace(base, v_S_max=v_S_max)
    if law == "mpc":
        base = dataclasses.replace(base, u_min=-v_S_max, u_max=v_S_max)
    return base


def candidates(
    law: str,
    budget: int,
    seed: int = 0,
    v_S_max: float | None = None,
    weak_observer: bool = False,
) -> list[rf.ControllerConfig]:
    """``budget`` settings of ``law`` on :func:`base_config`: its defaults, then
    random draws from :data:`SPACES` (one candidate if the law has no knob)."""
    base = base_config(law, v_S_max, weak_observer)
    knobs = SPACES[law]
    if not knobs:
        return [base]
    rng = np.random.default_rng([seed, sorted(SPACES).index(law)])
    return [base] + [_draw(base, knobs, rng) for _ in range(budget - 1)]
