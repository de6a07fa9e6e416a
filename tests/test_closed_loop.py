"""The closed loop (trajectory planning, controller, simulation, demo)."""

import subprocess
import sys

import numpy as np
import pytest

import rackfeeder as rf


@pytest.fixture(scope="module")
def paper_runs():
    p = rf.Params.lab_rig()
    traj = rf.scenarios.paper(p)
    return traj, {
        "frozen": rf.simulate(traj, params=p, controller=rf.ControllerConfig()),
        "planned": rf.simulate(
            traj, params=p, controller=rf.ControllerConfig(scheduling="planned")
        ),
        "ff": rf.simulate(traj, params=p, controller=rf.ControllerConfig(mpc=False)),
        "blended": rf.simulate(traj, params=p, controller=rf.ControllerConfig(reference="blended")),
    }


def test_paper_scenario_acceptance(paper_runs):
    traj, runs = paper_runs
    m = runs["frozen"].metrics
    assert m["max_abs_e_y_motion"] <= 1.5e-3
    assert m["max_abs_e_y_arrived"] <= 0.05e-3
    assert m["max_abs_e_x"] <= 0.5e-3
    # The strict rest figure includes the horizon before a move, where the MPC
    # already acts (paper x_d and u^(d) are inconsistent at a move's start).
    assert m["max_abs_e_y_rest"] <= 0.15e-3
    ff = runs["ff"].metrics
    assert ff["max_abs_e_y_motion"] > 2 * m["max_abs_e_y_motion"]
    assert runs["planned"].metrics["max_abs_e_y_motion"] <= m["max_abs_e_y_motion"]


def test_blended_target_rests_exactly(paper_runs):
    """Beyond the paper: the blended target does not act ahead of a move (strict rest
    figure and the beam's residual motion vanish) and keeps the paper's motion figure."""
    traj, runs = paper_runs
    paper_m = runs["frozen"].metrics
    m = runs["blended"].metrics
    assert m["max_abs_e_y_rest"] <= 1e-6
    assert m["residual_v_1"] <= 1e-6
    assert m["max_abs_e_x"] <= 0.5e-3
    assert m["max_abs_e_y_motion"] == pytest.approx(paper_m["max_abs_e_y_motion"], rel=0.01)
    for removed in ("inverse", "anchored"):
        with pytest.raises(ValueError, match=removed):
            rf.simulate(traj, controller=rf.ControllerConfig(reference=removed))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="reference"):
        rf.simulate(traj, controller=rf.ControllerConfig(reference="bogus"))  # type: ignore[arg-type]


def test_signals_are_consistent(paper_runs):
    traj, runs = paper_runs
    r = runs["frozen"]
    n = len(traj)
    for name in ("t", "y_K", "y_Kd", "x_K", "x_Kd", "v_1", "v_1d", "u_y", "u_x"):
        arr = getattr(r, name)
        assert arr.shape == (n,) and arr.dtype == np.float64
    np.testing.assert_array_equal(r.t, traj.t)
    np.testing.assert_array_equal(r.y_Kd, traj.y[:, 0])
    np.testing.assert_array_equal(r.x_Kd, traj.x[:, 0])
    # Metrics recomputed independently from the signals and the rest mask.
    rest = traj.rest_mask(0.5)
    e = r.y_Kd - r.y_K
    assert r.metrics["max_abs_e_y_motion"] == pytest.approx(np.abs(e[~rest]).max(), rel=1e-12)
    assert r.metrics["max_abs_e_y_rest"] == pytest.approx(np.abs(e[rest]).max(), rel=1e-12)
    assert r.metrics["rms_e_y"] == pytest.approx(np.sqrt(np.mean(e[~rest] ** 2)), rel=1e-12)
    assert r.metrics["max_abs_e_x"] == pytest.approx(np.abs(r.x_Kd - r.x_K).max(), rel=1e-12)
    assert r.metrics["residual_v_1"] == pytest.approx(np.abs(r.v_1[rest]).max(), rel=1e-12)
    assert np.all(np.abs(r.u_y) <= 3.0) and np.all(np.abs(r.u_x) <= 2.5)
    # y_K = y_S + c2(kappa) v_1 (43) holds along the run.
    kappa = r.x_K / rf.Params.lab_rig().l
    np.testing.assert_allclose(r.y_K, r.y_S + kappa**2 * (3 - kappa) / 2 * r.v_1, atol=1e-12)


def _settle(r, t_from, level):
    idx = np.nonzero((r.t >= t_from) & (np.abs(r.v_1) >= level))[0]
    return None if idx[-1] + 1 >= r.t.size else r.t[idx[-1] + 1] - t_from


def test_fig8_disturbance():
    p = rf.Params.lab_rig()
    rest = rf.plan_moves([(0.5, 0.5 * p.l)], dwell=22.0)
    on = rf.simulate(
        rest, params=p, plant=rf.PlantConfig(disturbance_v_1=0.01, disturbance_t_on=1.0)
    )
    assert on.v_1[0] == pytest.approx(0.01)
    assert _settle(on, 1.0, 5e-4) <= 0.5
    assert np.abs(on.u_y).max() <= 2.5
    off = rf.simulate(
        rest, params=p, plant=rf.PlantConfig(disturbance_v_1=0.01, disturbance_t_on=float("inf"))
    )
    assert np.all(off.u_y == 0.0)
    assert _settle(off, 0.0, 5e-4) is None  # not within 22 s
    # The free decay follows the first mode's damping ratio (independent check).
    f, zeta = rf.model.first_mode(p, 0.5)
    t_peak = off.t[off.t > 20.0]
    env = np.abs(off.v_1[off.t > 20.0]).max()
    expected = 0.01 * np.exp(-zeta * 2 * np.pi * f * t_peak[0])
    assert env == pytest.approx(expected, rel=0.05)


def test_noise_and_delay_are_deterministic_per_seed():
    p = rf.Params.lab_rig()
    traj = rf.plan_moves([(0.0, 0.45), (1.0, 1.0)], dwell=0.5)
    plant = rf.PlantConfig(noise=True, delay_steps=1)
    a = rf.simulate(traj, params=p, plant=plant, seed=3)
    b = rf.simulate(traj, params=p, plant=plant, seed=3)
    c = rf.simulate(traj, params=p, plant=plant, seed=4)
    np.testing.assert_array_equal(a.u_y, b.u_y)
    assert not np.array_equal(a.u_y, c.u_y)


def test_model_mismatch_still_tracks():
    p = rf.Params.lab_rig()
    traj = rf.scenarios.paper(p)
    r = rf.simulate(traj, params=p, plant_params=p.replace(m_K=7.5, T_1y=0.022))
    assert r.metrics["max_abs_e_y_motion"] < 3e-3


def test_bad_settings_raise_clear_errors():
    p = rf.Params.lab_rig()
    traj = rf.plan_moves([(0.0, 0.45), (0.2, 0.45)], dwell=0.1)
    with pytest.raises(ValueError, match="horizon"):
        rf.simulate(traj, params=p, controller=rf.ControllerConfig(horizon=0))
    with pytest.raises(ValueError, match="scheduling"):
        rf.simulate(traj, params=p, controller=rf.ControllerConfig(scheduling="sometimes"))
    with pytest.raises(ValueError, match="mu"):
        rf.simulate(traj, params=p, controller=rf.ControllerConfig(mu=-1.0))
    with pytest.raises(ValueError, match="K_R"):
        rf.simulate(traj, params=p, controller=rf.ControllerConfig(K_R=float("nan")))
    with pytest.raises(ValueError, match="delay_steps"):
        rf.simulate(traj, params=p, plant=rf.PlantConfig(delay_steps=-1))
    with pytest.raises(ValueError, match="seed"):
        rf.simulate(traj, params=p, seed=-1)
    with pytest.raises(TypeError):
        rf.simulate(traj, params=p, controller={"horizon": 3})
    too_high = rf.plan_moves([(0.0, 0.45), (0.2, 1.9)], dwell=0.1)
    with pytest.raises(ValueError, match="outside the beam"):
        rf.simulate(too_high, params=p)


def test_run_file(tmp_path):
    run = tmp_path / "run.toml"
    run.write_text(
        '[trajectory]\nsource = "waypoints"\nwaypoints = [[0.0, 0.45], [0.5, 0.9]]\n'
        "dwell = 0.5\n[controller]\nhorizon = 30\n[plant]\nnoise = true\nseed = 1\n"
    )
    from rackfeeder.runconfig import run_from_toml

    r = run_from_toml(run)
    assert r.t.size == len(rf.plan_moves([(0.0, 0.45), (0.5, 0.9)], dwell=0.5))
    assert 0 < r.metrics["max_abs_e_y_motion"] < 3e-3  # noisy sensors
    run.write_text("[controller]\nhorizn = 30\n")
    with pytest.raises(ValueError, match="horizn"):
        run_from_toml(run)


def test_demo_cli_writes_report(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run(
        [sys.executable, "-m", "rackfeeder.cli", "demo", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "MPC M=35 frozen (paper)" in proc.stdout
    assert (out / "report.md").exists()
    for f in ("fig4_trajectories", "fig5_6_errors", "fig7_bending", "fig8_disturbance"):
        assert (out / f"{f}.png").stat().st_size > 10_000
    bad = subprocess.run(
        [sys.executable, "-m", "rackfeeder.cli", "model", "--kappa", "2"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "kappa" in bad.stderr


def test_payload_scheduling_beats_unscheduled():
    """+100 % payload at the first waypoint: the scheduled controller tracks better."""
    p = rf.Params.lab_rig()
    traj = rf.scenarios.paper(p)
    runs = {
        sched: rf.simulate(
            traj,
            params=p,
            plant=rf.PlantConfig(
                payload_waypoint=1, payload_m_K=2 * p.m_K, payload_scheduled=sched
            ),
        )
        for sched in (False, True)
    }
    assert runs[True].metrics["max_abs_e_y_motion"] < runs[False].metrics["max_abs_e_y_motion"]
    # Before the payload change both runs are identical.
    t_end = traj.moves[0].t_end
    before = traj.t < t_end
    np.testing.assert_array_equal(runs[True].u_y[before], runs[False].u_y[before])
    with pytest.raises(ValueError, match="payload.waypoint"):
        rf.simulate(traj, params=p, plant=rf.PlantConfig(payload_waypoint=9, payload_m_K=9.0))
    with pytest.raises(rf.ParameterError, match="m_K"):
        rf.simulate(traj, params=p, plant=rf.PlantConfig(payload_waypoint=1, payload_m_K=-1.0))


def test_kalman_observer_compensates_the_delay():
    """Rig sensors (positions + gauge, noise) and one sample of delay, N = 1 truth plant
    with the energy-consistent design model: finite differences cost ~v*t_s, the Kalman
    filter with delay compensation does not."""
    p = rf.Params.lab_rig()
    traj = rf.scenarios.paper(p)
    plant = rf.PlantConfig(kind="truth", modes=1, noise=True, delay_steps=1)
    res = {
        obs: rf.simulate(
            traj,
            params=p,
            controller=rf.ControllerConfig(observer=obs, cage_inertia="energy"),
            plant=plant,
        )
        for obs in ("finite_difference", "kalman")
    }
    fd, kf = res["finite_difference"].metrics, res["kalman"].metrics
    assert fd["max_abs_e_y_motion"] > 4e-3  # about 2 m/s * 3 ms
    assert kf["max_abs_e_y_motion"] < 1.5e-3
    assert kf["max_abs_e_x"] < 1.0e-3


def test_truth_plant_kind_tracks_with_the_energy_consistent_model():
    """With N = 1 and the energy-consistent cage term the design model is the truth
    plant's own model at frozen kappa: a horizontal move at fixed height tracks well."""
    p = rf.Params.lab_rig()
    traj = rf.plan_moves([(0.0, 0.5 * p.l), (0.8, 0.5 * p.l)], dwell=0.3)
    cfg = rf.ControllerConfig(cage_inertia="energy")
    design = rf.simulate(traj, params=p, controller=cfg)
    truth = rf.simulate(traj, params=p, controller=cfg, plant=rf.PlantConfig(kind="truth", modes=1))
    assert truth.metrics["max_abs_e_y_motion"] < 1.5e-3
    assert design.metrics["max_abs_e_y_motion"] < 5e-3
    with pytest.raises(ValueError, match="kind"):
        rf.simulate(traj, params=p, plant=rf.PlantConfig(kind="real"))
    with pytest.raises(ValueError, match="observer"):
        rf.simulate(traj, params=p, controller=rf.ControllerConfig(observer="luenberger"))
