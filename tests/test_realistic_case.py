"""Acceptance of the realistic-plant issue on the truth plant (N = 3 Ritz functions, rig
sensors with noise, one sample of delay), asserted where it is met and pinned where it is
not (see docs/comparison.md for the full table)."""

import numpy as np
import pytest

import rackfeeder as rf

P = rf.Params.lab_rig()


def _corner(m_K: float, E: float, T_1y: float) -> rf.Params:
    """lab_rig with m_K, E, T_1y scaled by these factors and T_1x +10 %."""
    return P.replace(m_K=m_K * P.m_K, E=E * P.E, T_1y=T_1y * P.T_1y, T_1x=1.1 * P.T_1x)


#: The issue's plant: m_K +25 %, E -5 %, T_1y +10 %, T_1x +10 %.
MISMATCH = _corner(1.25, 0.95, 1.1)
PLANT = rf.PlantConfig(kind="truth", modes=3, noise=True, delay_steps=1)


def modal(horizon: int, eta: float, **kw) -> rf.ControllerConfig:
    return rf.ControllerConfig(
        observer="kalman_modal", cage_inertia="energy", horizon=horizon, eta=eta, **kw
    )


#: Controller 3 of the comparison: the paper's MPC with the modal Kalman observer, delay
#: compensation, the energy-consistent design model and the blended terminal target
#: (anchored while the plan rests, the paper's x_d in motion), M = 36, eta = 0.15.
CONTROLLER_3 = modal(36, 0.15, mu=1e-7, reference="blended")


@pytest.fixture(scope="module")
def paper() -> rf.Trajectory:
    return rf.scenarios.paper(P)


def on_mismatched_plant(traj, controller, design=P, seed: int = 0):
    """One run on the realistic case: truth plant N = 3 with MISMATCH, noise, delay 1."""
    return rf.simulate(
        traj, params=design, plant_params=MISMATCH, controller=controller, plant=PLANT, seed=seed
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_controller_3_meets_the_bounds_with_nominal_parameters(paper, seed):
    """The issue's acceptance 2: controller 3 designed on lab_rig against the mismatched
    plant (m_K +25 %, T_1y +10 %, E -5 %, T_1x +10 %), noise, one sample of delay:
    motion <= 2.0 mm, at rest <= 0.05 mm (the strict figure: every sample the plan
    rests), e_x <= 1.0 mm; for three noise seeds."""
    r = on_mismatched_plant(paper, CONTROLLER_3, seed=seed)
    m = r.metrics
    assert m["max_abs_e_y_motion"] <= 2.0e-3
    assert m["max_abs_e_y_rest"] <= 0.05e-3
    assert m["max_abs_e_x"] <= 1.0e-3
    assert np.abs(r.u_y).max() <= 3.0


def test_the_blended_target_is_what_meets_the_rest_bound(paper):
    """The same controller with the paper's terminal target x_d(t_k + T_P): motion within
    the bound, but it acts ahead of each move and misses the strict rest figure."""
    r = on_mismatched_plant(paper, modal(36, 0.15, mu=1e-7, reference="paper"))
    m = r.metrics
    assert m["max_abs_e_y_motion"] <= 2.0e-3
    assert m["max_abs_e_y_rest"] > 0.05e-3


def test_identified_parameters_meet_the_bounds_with_margin(paper):
    """Controller 3 with the plant's parameters (what rf.identify recovers), M = 45,
    eta = 0.3: well inside every bound."""
    r = on_mismatched_plant(paper, modal(45, 0.3, mu=1e-7, reference="blended"), MISMATCH)
    m = r.metrics
    assert m["max_abs_e_y_motion"] <= 1.5e-3
    assert m["max_abs_e_y_rest"] <= 0.05e-3
    assert m["max_abs_e_x"] <= 1.0e-3


def test_the_papers_tuning_is_not_robust_to_the_mismatch(paper):
    """Pinned: the paper's own M = 35, eta = 1 on this case stays bounded (with the
    modal observer's higher-mode process noise) but misses the bounds by far."""
    r = on_mismatched_plant(paper, modal(35, 1.0))
    m = r.metrics
    assert m["max_abs_e_y_motion"] > 2.0e-3
    assert m["max_abs_e_y_rest"] > 0.1e-3


#: The preset robust over the whole mismatch box (longer horizon, more regularisation):
#: controller 3's structure with M = 50, eta = 0.5, mu = 1e-5.
ROBUST = rf.ControllerConfig.robust()


def test_the_robust_tuning_stays_bounded_over_the_mismatch_box(paper):
    """M = 50, eta = 0.5, mu = 1e-5 over the corners of m_K +-25 %, E +-5 %, T_1y +-10 %
    (T_1x +10 %): rest <= 0.05 mm everywhere, motion within 4 mm (within 2.0 mm in the
    lighter/stiffer half; 3.7 mm in the issue's corner)."""
    worst_motion, worst_rest, within = 0.0, 0.0, 0
    for m_K in (0.75, 1.0, 1.25):
        for E in (0.95, 1.05):
            for T_1y in (0.9, 1.1):
                plant = _corner(m_K, E, T_1y)
                m = rf.simulate(
                    paper, params=P, plant_params=plant, controller=ROBUST, plant=PLANT
                ).metrics
                worst_motion = max(worst_motion, m["max_abs_e_y_motion"])
                worst_rest = max(worst_rest, m["max_abs_e_y_rest"])
                within += m["max_abs_e_y_motion"] <= 2.0e-3
    assert worst_rest <= 0.05e-3
    assert 2.0e-3 < worst_motion <= 4.0e-3
    assert within >= 4


def test_controller_3_is_not_robust_to_a_stiffer_lighter_plant(paper):
    """Pinned: controller 3's short horizon and small step width are tuned to the issue's
    (heavier, softer) plant; with E +5 % and m_K -25 % the same loop diverges to the
    command limit, where the robust tuning stays within 3.6 mm."""
    stiff = _corner(0.75, 1.05, 0.9)
    r = rf.simulate(paper, params=P, plant_params=stiff, controller=CONTROLLER_3, plant=PLANT)
    assert r.metrics["max_abs_e_y_motion"] > 0.1
    assert np.abs(r.u_y).max() == pytest.approx(3.0)
    ok = rf.simulate(paper, params=P, plant_params=stiff, controller=ROBUST, plant=PLANT)
    assert ok.metrics["max_abs_e_y_motion"] <= 4.0e-3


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
