"""The comparison harness and its baseline controllers (``rackfeeder compare``).

Fast tests use a short plan (one move of 0.6 m) or the paper's first move; the
full paper scenario is ``@pytest.mark.slow`` (run with RF_SLOW=1).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import rackfeeder as rf
from rackfeeder import compare
from rackfeeder.baselines import (
    V_MAX,
    FeedforwardOnly,
    KalmanFilter,
    Reference,
    ZvdShaperP,
    condensed,
    design_lqr,
    zvd_shaper,
)

slow = pytest.mark.skipif(os.environ.get("RF_SLOW") != "1", reason="slow: set RF_SLOW=1")


@pytest.fixture(scope="module")
def p() -> rf.Params:
    return rf.Params.lab_rig()


@pytest.fixture(scope="module")
def short(p: rf.Params) -> rf.Trajectory:
    """One short synchronous move with the cage climbing, 0.6 s dwell around it."""
    return rf.plan_moves([(0.0, 0.45), (0.6, 0.9)], dwell=0.6)


@pytest.fixture(scope="module")
def short_runs(p: rf.Params, short: rf.Trajectory) -> dict[str, compare.Row]:
    pytest.importorskip("scipy")
    pytest.importorskip("osqp")
    rows = compare.run_comparison(short, p, only=[1, 7, 9])  # the Python baselines
    return {r.name: r for r in rows}


# ---- ZVD shaper ----------------------------------------------------------


@pytest.mark.parametrize(("f", "zeta"), [(3.5, 0.0045), (2.3, 0.0), (4.0, 0.2)])
def test_zvd_impulses_sum_to_one_and_are_ordered(f: float, zeta: float) -> None:
    amps, times = zvd_shaper(f, zeta)
    assert amps.shape == times.shape == (3,)
    assert math.isclose(amps.sum(), 1.0, rel_tol=0, abs_tol=1e-15)
    assert np.all(amps > 0) and np.all(np.diff(times) > 0) and times[0] == 0.0
    t_d = 1.0 / (f * math.sqrt(1 - zeta**2))
    assert math.isclose(times[-1], t_d, rel_tol=1e-14)


@pytest.mark.parametrize(("f", "zeta"), [(3.5, 0.0045), (2.47, 0.0032), (5.0, 0.1)])
def test_zvd_cancels_a_damped_mode_scipy(f: float, zeta: float) -> None:
    """Independent check: the shaped step on w^2/(s^2 + 2 zeta w s + w^2), each
    impulse's step response from scipy.signal, leaves no residual vibration."""
    signal = pytest.importorskip("scipy.signal")
    w = 2 * math.pi * f
    sys = signal.lti([w * w], [1.0, 2 * zeta * w, w * w])
    amps, times = zvd_shaper(f, zeta)
    dt = times[-1] / 1000  # the impulses fall on samples 0, 500, 1000
    t = dt * np.arange(1000 + int(5.0 / f / dt))

    def response(u: np.ndarray) -> np.ndarray:  # exact for a piecewise constant input
        return signal.lsim(sys, u, t, interp=False)[1]

    shaped_u = sum(a * (t >= ti - 0.5 * dt) for a, ti in zip(amps, times, strict=True))
    after = t >= times[-1] - 0.5 * dt
    shaped = response(shaped_u.astype(float))[after]
    plain = response(np.ones_like(t))[after]
    residual = np.max(np.abs(shaped - 1.0))
    assert residual < 1e-9, residual
    # ... whereas the unshaped step still rings with (nearly) its full amplitude
    assert np.max(np.abs(plain - 1.0)) > 0.3


def test_zvd_rejects_bad_modes() -> None:
    with pytest.raises(ValueError, match="frequency"):
        zvd_shaper(0.0, 0.01)
    with pytest.raises(ValueError, match="damping"):
        zvd_shaper(3.0, 1.0)


def test_zvd_uses_the_first_mode_at_kappa(p: rf.Params, short: rf.Trajectory) -> None:
    ctrl = ZvdShaperP(p, Reference.build(short, p))
    for kappa in (0.25, 0.5, 0.85):
        f, zeta = rf.model.first_mode(p, kappa)
        amps, times = ctrl.shaper(kappa)
        a_ref, t_ref = zvd_shaper(f, zeta)
        np.testing.assert_allclose(times, t_ref, rtol=1e-3)
        np.testing.assert_allclose(amps, a_ref, rtol=1e-3)


# ---- LQR -------------------------------------------------------------------


@pytest.mark.parametrize("method", ["euler", "zoh"])
def test_lqr_gains_stabilise_every_grid_point(p: rf.Params, method: str) -> None:
    pytest.importorskip("scipy")
    d = design_lqr(p, 0.003, method=method)
    rho = d.spectral_radii()
    assert rho.shape == (21,) and np.all(rho < 1.0), rho
    # and the gains interpolated between grid points still stabilise
    for kappa in np.linspace(0.0, 1.0, 57):
        ss = rf.model.state_space(p, kappa)
        a, b = rf.model.discretize(ss.A, ss.B[:, 0], 0.003, method=method)
        assert np.max(np.abs(np.linalg.eigvals(a - np.outer(b, d.gain(kappa))))) < 1.0


def test_kalman_filter_converges_on_the_design_model(p: rf.Params, short: rf.Trajectory) -> None:
    """On a noise-free N = 1 plant of the design parameters, the delay-compensated
    estimate follows the true state."""
    pytest.importorskip("scipy")
    ref = Reference.build(short, p)
    sensors = rf.SensorConfig(noise=False, delay_steps=2)
    plant = rf.Plant(p, modes=1, sensors=sensors, y_S=0.0, x_K=0.45)
    kf = KalmanFilter(p, short.ts)
    meas = plant.measurement
    errs = []
    for k in range(len(short)):
        s = plant.state
        x_hat = kf.update(k, meas, meas.x_K / p.l)
        errs.append(np.abs(x_hat - [s["y_S"], s["v_1"], s["y_S_dot"], s["v_1_dot"]]))
        kf.applied(ref.u_d[k])
        meas = plant.step(ref.u_d[k], 0.0)
    errs = np.array(errs)
    assert errs[:, 0].max() < 2e-4  # y_S within 0.2 mm (quantisation 10 um)
    assert errs[-100:, 0].max() < 2e-5 and errs[-100:, 2].max() < 2e-3


# ---- QP-MPC ----------------------------------------------------------------


def test_condensed_prediction_matches_simulation(p: rf.Params) -> None:
    ss = rf.model.state_space(p, 0.4)
    a, b = rf.model.discretize(ss.A, ss.B[:, 0], 0.003)
    phi, gamma = condensed(a, b, 7)
    rng = np.random.default_rng(0)
    x0, u = rng.normal(size=4), rng.normal(size=7)
    x, xs = x0.copy(), []
    for ui in u:
        x = a @ x + b * ui
        xs.append(x)
    np.testing.assert_allclose(phi @ x0 + gamma @ u, np.concatenate(xs), rtol=1e-12, atol=1e-12)


def test_osqp_mpc_respects_its_hard_bound(p: rf.Params, short: rf.Trajectory) -> None:
    """With a bound below the feedforward peak the bound is active and held."""
    pytest.importorskip("osqp")
    from rackfeeder.baselines import OsqpMpc

    peak = float(np.max(np.abs(Reference.build(short, p).u_d)))
    bound = 0.8 * peak
    run = compare.run_python(
        "qp", lambda p_, r_, y0: OsqpMpc(p_, r_, u_max=bound, y_S0=y0), short, p, compare.Case()
    )
    assert np.max(np.abs(run.u_y)) <= bound + 1e-12
    assert np.sum(np.abs(run.u_y) > bound - 1e-6) > 10  # the bound was active
    assert run.extra["failures"] == 0
    assert len(run.extra["solve_ns"]) == len(short)
    m = compare.compute_metrics(short, run)
    assert m["max_abs_e_y_rest"] < 1e-3  # still arrives


def test_osqp_mpc_rejects_a_bound_above_the_drive_limit(p: rf.Params, short: rf.Trajectory):
    pytest.importorskip("osqp")
    from rackfeeder.baselines import OsqpMpc

    with pytest.raises(ValueError, match="u_max"):
        OsqpMpc(p, Reference.build(short, p), u_max=5.0)


# ---- the harness -------------------------------------------------------------


def test_each_python_baseline_runs_within_the_velocity_limits(
    short_runs: dict[str, compare.Row], short: rf.Trajectory
) -> None:
    assert len(short_runs) == 3
    for name, row in short_runs.items():
        assert row.run is not None and row.metrics is not None, (name, row.note)
        run = row.run
        assert len(run.t) == len(short)
        assert np.all(np.isfinite(run.u_y)) and np.all(np.isfinite(run.y_K))
        assert np.max(np.abs(run.u_y)) <= V_MAX[0] + 1e-12, name
        assert np.max(np.abs(run.u_x)) <= V_MAX[1] + 1e-12, name
        assert np.all(run.cycle_ns > 0)
        # every baseline brings the cage to the target (stable, no drift)
        assert row.metrics["max_abs_e_y_arrived"] < 5e-3, (name, row.metrics)
    qp = next(r for n, r in short_runs.items() if n.startswith("6"))
    assert qp.metrics is not None and qp.metrics["max_abs_u_y"] <= 2.5 + 1e-12


def test_feedback_beats_feedforward_at_rest(short_runs: dict[str, compare.Row]) -> None:
    rest = {n[0]: r.metrics["max_abs_e_y_rest"] for n, r in short_runs.items() if r.metrics}
    assert rest["4"] < rest["1"] and rest["6"] < rest["1"]


def test_the_shaping_row_is_scored_against_its_own_shaped_plan(
    p: rf.Params, short: rf.Trajectory
) -> None:
    (row,) = compare.run_comparison(short, p, only=[8])
    assert row.name.startswith("5 ZVD") and row.run is not None and row.metrics is not None
    name, how = compare.CONTROLLERS[7]
    assert isinstance(how, compare.RustRun) and how.controller.shaper == "zvd"
    plan = rf.shaped_plan(short, p, how.controller)
    # The run follows the shaped plan, which arrives one damped period later.
    (m0,), (m1,) = short.moves, plan.moves
    assert m1.added_time > 0.2 and m1.duration == pytest.approx(m0.duration + m1.added_time)
    assert len(row.run.t) == len(plan)
    np.testing.assert_array_equal(row.run.y_Kd, plan.y[:, 0])
    assert "shaped plan" in row.note and f"{m1.added_time:.3f}" in row.note
    # Against its own plan the cage arrives within a millimetre, at rest.
    assert row.metrics["max_abs_e_y_rest"] < 1e-3
    assert row.metrics["residual_v_1"] < 1e-3


def _busy(traj: rf.Trajectory, t: np.ndarray, after: float) -> np.ndarray:
    """Samples inside a (non-zero) move or less than ``after`` s after its end."""
    busy = np.zeros(t.size, dtype=bool)
    for m in traj.moves:
        if m.duration > 0:
            busy |= (t >= m.t_start) & (t < m.t_end + after)
    return busy


def test_metrics_match_their_definitions_on_rf_simulate_signals(
    p: rf.Params, short: rf.Trajectory
) -> None:
    """The run metrics (Rust) of rf.simulate and of compute_metrics equal numpy
    evaluations of the definitions on the recorded signals."""
    res = rf.simulate(short, params=p, plant_params=p.replace(m_K=7.5))
    lookahead = 35 * short.ts
    t, e = res.t, np.abs(res.y_Kd - res.y_K)
    rest = ~_busy(short, t, compare.SETTLE)
    motion = ~rest
    arrived = rest & ~_busy(short, t + lookahead, 0.0)
    assert rest.any() and motion.any() and (rest & ~arrived).any()
    expected = {
        "max_abs_e_y_motion": e[motion].max(),
        "max_abs_e_y_rest": e[rest].max(),
        "max_abs_e_y_arrived": e[arrived].max(),
        "rms_e_y": np.sqrt(np.mean(e[motion] ** 2)),
        "residual_v_1": np.abs(res.v_1[rest]).max(),
        "max_abs_e_x": np.abs(res.x_Kd - res.x_K).max(),
        "max_abs_u_y": np.abs(res.u_y).max(),
        "max_abs_u_x": np.abs(res.u_x).max(),
    }
    run = compare.Run(
        "x",
        res.t,
        res.y_K,
        res.y_Kd,
        res.x_K,
        res.x_Kd,
        res.v_1,
        res.u_y,
        res.u_x,
        res.cycle_time * 1e9,
        "rust",
    )
    m = compare.compute_metrics(short, run, lookahead=lookahead)
    for key, want in expected.items():
        assert res.metrics[key] == pytest.approx(want, rel=1e-12, abs=1e-15), key
        assert m[key] == pytest.approx(want, rel=1e-12, abs=1e-15), key


def test_feedforward_matches_rust_feedforward_on_the_same_plant(p: rf.Params, short) -> None:
    """Baseline 1 stepped from Python equals rf.simulate(law="feedforward_only") on the truth plant
    (same plant, same reference) when noise is off -- if this build has it."""
    try:
        plant_cfg = rf.PlantConfig(kind="truth", modes=3, noise=False, delay_steps=1)
    except TypeError:
        pytest.skip("rf.PlantConfig(kind='truth') not in this build")
    case = compare.Case(noise=False)
    res = rf.simulate(
        short,
        params=p,
        plant_params=case.plant_params(p),
        controller=rf.ControllerConfig(law="feedforward_only"),
        plant=plant_cfg,
    )
    run = compare.run_python("ff", lambda p_, r_, y0: FeedforwardOnly(p_, r_), short, p, case)
    np.testing.assert_allclose(run.u_y, res.u_y, atol=1e-12)
    np.testing.assert_allclose(run.y_K, res.y_K, atol=1e-6)


def test_table_has_a_row_per_controller(p: rf.Params, short: rf.Trajectory) -> None:
    pytest.importorskip("scipy")
    rows = compare.run_comparison(short, p, only=[1, 2, 3, 4, 5])
    rows += [compare.Row(n, None, None, "not run in this test") for n, _ in compare.CONTROLLERS[5:]]
    table = compare.markdown_table(rows)
    lines = [ln for ln in table.splitlines() if ln.startswith("| ")]
    assert len(lines) == 1 + len(compare.CONTROLLERS)  # header + one row per controller
    assert [ln.split(" | ")[0][2:4] for ln in lines[1:]] == [
        "1 ",
        "2 ",
        "3 ",
        "3b",
        "3c",
        "3d",
        "4 ",
        "5 ",
        "6 ",
    ]
    cells = [ln.replace("\\|", "").count("|") for ln in lines]  # \| is a literal bar
    assert len(set(cells)) == 1


def test_compare_is_deterministic(p: rf.Params, short: rf.Trajectory) -> None:
    pytest.importorskip("scipy")
    a = compare.run_comparison(short, p, only=[7])[0].run
    b = compare.run_comparison(short, p, only=[7])[0].run
    assert a is not None and b is not None
    np.testing.assert_array_equal(a.y_K, b.y_K)
    np.testing.assert_array_equal(a.u_y, b.u_y)


def test_cli_quick_writes_table_and_figures(tmp_path, monkeypatch) -> None:
    """`rackfeeder compare --quick` end to end (first move of the paper scenario)."""
    pytest.importorskip("scipy")
    pytest.importorskip("osqp")
    from rackfeeder.cli import main

    assert main(["compare", "--quick", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "comparison.md").read_text()
    assert report.count("\n| ") == 1 + len(compare.CONTROLLERS)
    assert (tmp_path / "compare_e_y.png").stat().st_size > 0
    assert (tmp_path / "compare_v_1_arrival.png").stat().st_size > 0


@slow
@pytest.mark.slow
def test_full_paper_scenario(p: rf.Params) -> None:
    pytest.importorskip("osqp")
    traj = rf.scenarios.paper(p)
    rows = compare.run_comparison(traj, p)
    assert len(rows) == len(compare.CONTROLLERS)
    for r in rows:
        if r.run is None:
            continue
        assert np.max(np.abs(r.run.u_y)) <= V_MAX[0] + 1e-12
    lqr = rows[3].metrics
    assert lqr is not None and lqr["max_abs_e_y_arrived"] < 1e-3
