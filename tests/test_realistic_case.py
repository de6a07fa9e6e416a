"""Acceptance of the realistic-plant issue on the truth plant (N = 3 Ritz functions, rig
sensors with noise, one sample of delay), asserted where it is met and pinned where it is
not (see docs/comparison.md for the full table)."""

import numpy as np
import pytest

import rackfeeder as rf

P = rf.Params.lab_rig()
MISMATCH = P.replace(m_K=1.25 * P.m_K, T_1y=1.1 * P.T_1y, E=0.95 * P.E, T_1x=1.1 * P.T_1x)
PLANT = rf.PlantConfig(kind="truth", modes=3, noise=True, delay_steps=1)


def modal(horizon: int, eta: float) -> rf.ControllerConfig:
    return rf.ControllerConfig(
        observer="kalman_modal", cage_inertia="energy", horizon=horizon, eta=eta
    )


@pytest.fixture(scope="module")
def paper() -> rf.Trajectory:
    return rf.scenarios.paper(P)


def test_identified_parameters_meet_the_tracking_bounds(paper):
    """Controller 3 with the plant's parameters (what rf.identify recovers): motion
    <= 2.0 mm, <= 0.05 mm after arrival, e_x <= 1.0 mm."""
    r = rf.simulate(
        paper, params=MISMATCH, plant_params=MISMATCH, controller=modal(50, 0.5), plant=PLANT
    )
    m = r.metrics
    assert m["max_abs_e_y_motion"] <= 2.0e-3
    assert m["max_abs_e_y_arrived"] <= 0.05e-3
    assert m["max_abs_e_x"] <= 1.0e-3
    assert np.abs(r.u_y).max() <= 3.0


def test_nominal_parameters_on_the_mismatched_plant(paper):
    """With lab_rig against the mismatched plant the bounds are not met: pinned figures
    (2.76 mm / 0.051 mm at M = 50, eta = 0.2), and the paper's M = 35, eta = 1 diverges
    to the command limit."""
    r = rf.simulate(paper, params=P, plant_params=MISMATCH, controller=modal(50, 0.2), plant=PLANT)
    m = r.metrics
    assert 2.0e-3 < m["max_abs_e_y_motion"] < 3.0e-3
    assert m["max_abs_e_y_arrived"] < 0.06e-3
    assert m["max_abs_e_x"] <= 1.0e-3
    paper_mpc = rf.simulate(
        paper, params=P, plant_params=MISMATCH, controller=modal(35, 1.0), plant=PLANT
    )
    assert paper_mpc.metrics["max_abs_e_y_motion"] > 0.1
    assert np.abs(paper_mpc.u_y).max() == pytest.approx(3.0)


def _settle(r, t_from: float, level: float):
    idx = np.nonzero((r.t >= t_from) & (np.abs(r.v_1) >= level))[0]
    return None if idx[-1] + 1 >= r.t.size else r.t[idx[-1] + 1] - t_from


def test_fig8_on_the_truth_plant():
    """A 10 mm tip deflection at rest at kappa = 0.5: below 5 % within 0.5 s once control
    is on; without control not within 20 s."""
    rest = rf.plan_moves([(0.5, 0.5 * P.l)], dwell=21.0)
    v0, t_on = 0.010, 1.0
    on = rf.simulate(
        rest,
        params=P,
        controller=modal(50, 0.5),
        plant=rf.PlantConfig(
            kind="truth",
            modes=3,
            noise=True,
            delay_steps=1,
            disturbance_v_1=v0,
            disturbance_t_on=t_on,
        ),
    )
    assert _settle(on, t_on, 0.05 * v0) <= 0.5
    assert np.abs(on.u_y).max() <= 2.5
    off = rf.simulate(
        rest,
        params=P,
        plant=rf.PlantConfig(
            kind="truth", modes=3, disturbance_v_1=v0, disturbance_t_on=float("inf")
        ),
    )
    assert np.all(off.u_y == 0.0)
    assert np.abs(off.v_1[off.t > 20.0]).max() > 0.05 * v0
