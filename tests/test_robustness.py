"""The industrial parameter set, its scenarios and the robustness harness."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import rackfeeder as rf


def test_industrial_mast_first_mode_by_hand() -> None:
    p = rf.Params.industrial_mast()
    # kappa = 0: a cantilever with the Rayleigh beam mass and the top mass, eq. (5)/(7).
    m22 = 33 / 140 * p.rho * p.A * p.l + 6 * p.rho * p.I_zB / (5 * p.l) + p.m_E
    k22 = 3 * p.E * p.I_zB / p.l**3 - 0.375 * p.rho * p.A * p.g - 6 * p.m_E * p.g / (5 * p.l)
    f, zeta = rf.model.first_mode(p, 0.0)
    assert f == pytest.approx(math.sqrt(k22 / m22) / (2 * math.pi), rel=1e-12)
    assert [round(rf.model.first_mode(p, k)[0], 2) for k in (0.0, 0.5, 1.0)] == [1.14, 1.02, 0.88]
    assert 0.008 < zeta < 0.012
    assert rf.Params.from_toml_str(p.to_toml_str()) == p


def test_industrial_scenario_respects_its_limits() -> None:
    p = rf.Params.industrial_mast()
    traj = rf.scenarios.industrial(p)
    lim = rf.Limits.industrial()
    assert traj.limits == lim
    assert len(traj.moves) == 4
    assert traj.y[0, 0] == 0.0 and traj.x[0, 0] == pytest.approx(0.25 * p.l)
    assert np.max(np.abs(traj.y[:, 1])) <= lim.v_y + 1e-9
    assert np.max(np.abs(traj.x[:, 1])) <= lim.v_x + 1e-9
    assert np.max(traj.y[:, 0]) == pytest.approx(15.0)


def test_mixed_scenario_has_a_long_y_a_y_only_and_an_x_only_move() -> None:
    p = rf.Params.lab_rig()
    traj = rf.scenarios.mixed(p, y_long=3.0)
    (a, b, c) = traj.moves
    assert a.start == pytest.approx((0.0, 0.25 * p.l)) and a.end == pytest.approx((3.0, 0.9 * p.l))
    assert b.start[1] == b.end[1] == pytest.approx(0.9 * p.l) and b.end[0] == 0.0
    assert c.start[0] == c.end[0] == 0.0 and c.end[1] == pytest.approx(0.25 * p.l)
    with pytest.raises(ValueError, match="y_long"):
        rf.scenarios.mixed(p, y_long=-1.0)


# ---- the box study and rf.tune ----

from rackfeeder.tuning import (  # noqa: E402
    ISSUE_BOX,
    Bounds,
    evaluate,
    machine_controller,
    payload_told,
    points,
    static_deflection,
    verdict,
)


def test_points_of_a_box() -> None:
    corners = points(ISSUE_BOX, "corners")
    assert len(corners) == 16
    assert {tuple(c.values()) for c in corners} >= {(0.75, 0.9, 0.8, 0.9), (2.0, 1.1, 1.2, 1.1)}
    mids = points(ISSUE_BOX, "midpoints")
    assert len(mids) == 9 and mids[0] == {"m_K": 1.375, "E": 1.0, "T_1y": 1.0, "T_1x": 1.0}
    train = points(ISSUE_BOX, "train", samples=4, seed=0)
    assert len(train) == 20
    held = corners + mids + points(ISSUE_BOX, "random", samples=8, seed=1)
    assert not {tuple(t.values()) for t in train} & {tuple(h.values()) for h in held}
    for t in train:
        for k, (lo, hi) in ISSUE_BOX.items():
            assert lo <= t[k] <= hi
    assert points(ISSUE_BOX, "random", samples=3, seed=5) == points(
        ISSUE_BOX, "random", samples=3, seed=5
    )


def test_bounds_scale_with_the_static_deflection() -> None:
    assert Bounds.for_machine(rf.Params.lab_rig(), rf.Limits.paper()) == Bounds()
    p, lim = rf.Params.industrial_mast(), rf.Limits.industrial()
    # |v_1| = M21 / K22 * a: the deflection the carriage acceleration causes at rest.
    m, _, k = rf.model.mass_damping_stiffness(p, 0.5)
    assert static_deflection(p, lim) == pytest.approx(m[1][0] / k[1][1] * 1.5, rel=1e-12)
    s = 1.5 * static_deflection(p, lim) / static_deflection(rf.Params.lab_rig(), rf.Limits.paper())
    b = Bounds.for_machine(p, lim)
    assert b.first_move == pytest.approx(s * 4e-3) and b.later_moves == pytest.approx(s * 2e-3)
    assert b.e_x == Bounds().e_x
    assert 3.0 < s < 6.0
    # Fig. 8: the deflection by the static deflection, the time by the first-mode period.
    f_lab, f = rf.model.first_mode(rf.Params.lab_rig(), 0.5)[0], rf.model.first_mode(p, 0.5)[0]
    assert b.fig8_v_1 == pytest.approx(s / 1.5 * 10e-3) and Bounds().fig8_v_1 == 10e-3
    assert b.fig8_settle == pytest.approx(0.5 * f_lab / f) and Bounds().fig8_settle == 0.5


def _row(first: float, later: float, rest: float, e_x: float) -> dict[str, object]:
    moves = [
        {"max_abs_e_y": first, "max_abs_e_y_rest": rest},
        {"max_abs_e_y": later, "max_abs_e_y_rest": 0.0},
    ]
    return {
        "moves": moves,
        "error": None,
        "max_abs_e_x": e_x,
        "max_abs_e_y_motion": max(first, later),
        "max_abs_e_y_rest": rest,
    }


def test_verdict_scores_against_each_bound() -> None:
    b = Bounds()
    v = verdict(_row(3e-3, 1e-3, 1e-5, 0.5e-3), b)
    assert v.passes and v.bounded and v.score == pytest.approx(0.75)
    v = verdict(_row(3e-3, 3e-3, 1e-5, 0.5e-3), b)
    assert not v.passes and v.score == pytest.approx(1.5)
    v = verdict(_row(1e-3, 1e-3, 1e-4, 0.5e-3), b)
    assert v.score == pytest.approx(2.0)
    v = verdict(_row(1e-3, 25e-3, 1e-5, 0.5e-3), b)
    assert not v.bounded
    failed = verdict({"moves": None, "error": "SolverError: x"}, b)
    assert failed.score == math.inf and not failed.bounded


def test_tune_reports_held_out_runs_and_writes_a_run_file(tmp_path: object) -> None:
    from pathlib import Path

    from rackfeeder.runconfig import load_run

    p = rf.Params.lab_rig()
    traj = {"first": rf.plan_moves([[0.0, 0.45], [1.5, 1.53]], dwell=1.0)}
    plant = rf.PlantConfig(kind="truth", modes=3, noise=True, delay_steps=1)
    res = rf.tune(
        p,
        {"m_K": (0.9, 1.1)},
        traj,
        budget=2,
        train_samples=1,
        test_samples=1,
        test_seeds=(1,),
        plant=plant,
        backend="serial",
    )
    assert len(res.candidates) == 2 and res.train_runs == 2 * 3
    assert res.candidates[0].controller == machine_controller(p, rf.Limits.paper())
    # Held out: 2 corners, 3 midpoints, 1 random point; none of them a training point.
    assert len(res.held_out) == 6 and {r.seed for r in res.held_out} == {1}
    train = {tuple(t.values()) for t in points({"m_K": (0.9, 1.1)}, "train", samples=1)}
    assert not train & {tuple(r.factors.values()) for r in res.held_out}
    best = min(res.candidates, key=lambda c: (c.worst_score, c.median_score))
    assert res.controller == best.controller
    path = Path(str(tmp_path)) / "tuned.toml"
    res.write_toml(path)
    run = load_run(path)
    assert run["controller"] == res.controller and run["params"] == p
    with pytest.raises(ValueError, match="differ"):
        rf.tune(p, {"m_K": (0.9, 1.1)}, traj, budget=1, test_seeds=(0,), backend="serial")


def test_an_industrial_tune_writes_a_run_file_of_the_industrial_scenario(tmp_path: object) -> None:
    from pathlib import Path

    from rackfeeder.runconfig import load_run
    from rackfeeder.tuning import machine_trajectory, run_toml

    p, lim = rf.Params.industrial_mast(), rf.Limits.industrial()
    assert (machine_trajectory(rf.Limits.paper()), machine_trajectory(lim)) == (
        "paper",
        "industrial",
    )
    res = rf.tune(
        p,
        {"m_K": (0.9, 1.1)},
        limits=lim,
        budget=1,
        train_samples=1,
        test_samples=1,
        test_seeds=(1,),
        backend="serial",
    )
    assert res.trajectory == "industrial"
    path = Path(str(tmp_path)) / "tuned.toml"
    res.write_toml(path)
    run = load_run(path)
    # The scenario the tune ran on, with the machine's limits (not the paper's).
    want = rf.scenarios.industrial(p)
    assert run["traj"].limits == lim
    assert np.array_equal(np.asarray(run["traj"].y), np.asarray(want.y))
    assert np.array_equal(np.asarray(run["traj"].x), np.asarray(want.x))
    assert run["controller"] == res.controller and run["params"] == p
    # The lab rig's file keeps the schema's default trajectory (the paper's).
    assert "[trajectory]" not in run_toml(rf.Params.lab_rig(), res.controller)
    with pytest.raises(ValueError, match="'mixed'"):
        run_toml(p, res.controller, "mixed")


def test_tune_searches_the_observer_noise_on_every_plant(tmp_path: object) -> None:
    from pathlib import Path

    from rackfeeder.runconfig import load_run
    from rackfeeder.tuning import OBSERVER_NOISE

    p = rf.Params.lab_rig()
    traj = {"first": rf.plan_moves([[0.0, 0.45], [1.5, 1.53]], dwell=1.0)}
    n3 = rf.PlantConfig(kind="truth", modes=3, noise=True, delay_steps=1)
    n6 = dataclasses.replace(n3, modes=6)
    kw = dict(budget=3, train_samples=1, test_samples=1, test_seeds=(1,), backend="serial")
    res = rf.tune(
        p, {"m_K": (0.9, 1.1)}, traj, plants=[n3, n6], observer_noise=True, disturbance=True, **kw
    )
    # Training and held-out runs on both plants, Fig. 8 held out on each too.
    assert res.train_runs == 3 * 2 * 3 and len(res.held_out) == 2 * 6
    assert len(res.held_out_fig8) == 2 * 6
    assert all(d.score == d.settling_time / 0.5 for d in res.held_out_fig8)
    base = res.candidates[0].controller.kalman
    for cand in res.candidates[1:]:
        k = cand.controller.kalman
        for name in OBSERVER_NOISE:
            ratio = getattr(k, name) / getattr(base, name)
            assert 0.1 <= ratio <= 10.0 and ratio != 1.0, (name, ratio)
        # The measurement noise levels are the sensors' and stay.
        assert (k.r_y_S, k.r_v_1, k.r_x_K) == (base.r_y_S, base.r_v_1, base.r_x_K)
    # Without observer_noise only M, eta, mu vary; the run file keeps the noise levels.
    plain = rf.tune(p, {"m_K": (0.9, 1.1)}, traj, plant=n3, **kw)
    assert all(c.controller.kalman == base for c in plain.candidates)
    assert plain.held_out_fig8 == []
    path = Path(str(tmp_path)) / "tuned.toml"
    res.write_toml(path)
    assert load_run(path)["controller"] == res.controller
    with pytest.raises(ValueError, match="plants"):
        rf.tune(p, {"m_K": (0.9, 1.1)}, traj, plants=[], **kw)


def test_tune_tries_each_candidate_with_a_rest_horizon() -> None:
    p = rf.Params.lab_rig()
    traj = {"first": rf.plan_moves([[0.0, 0.45], [1.5, 1.53]], dwell=1.0)}
    kw = dict(budget=2, train_samples=1, test_samples=1, test_seeds=(1,), backend="serial")
    res = rf.tune(p, {"m_K": (0.9, 1.1)}, traj, rest_horizons=(0.5,), **kw)
    assert len(res.candidates) == 4 and res.train_runs == 4 * 3
    plain, rested = res.candidates[:2], res.candidates[2:]
    for a, b in zip(plain, rested, strict=True):
        assert a.controller.rest_horizon == 0
        assert b.controller.rest_horizon == round(0.5 * a.controller.horizon)
        assert dataclasses.replace(b.controller, rest_horizon=0) == a.controller
    for bad in (0.0, 1.0, float("nan")):
        with pytest.raises(ValueError, match="rest_horizons"):
            rf.tune(p, {"m_K": (0.9, 1.1)}, traj, rest_horizons=(bad,), **kw)


def test_tune_tries_each_rest_horizon_candidate_with_a_rest_deflection() -> None:
    p = rf.Params.lab_rig()
    traj = {"first": rf.plan_moves([[0.0, 0.45], [1.5, 1.53]], dwell=1.0)}
    kw = dict(budget=2, train_samples=1, test_samples=1, test_seeds=(1,), backend="serial")
    b = Bounds.for_machine(p, rf.Limits.paper())
    res = rf.tune(
        p, {"m_K": (0.9, 1.1)}, traj, rest_horizons=(0.5,), rest_deflections=(0.02,), **kw
    )
    assert len(res.candidates) == 6
    plain, rested, gated = res.candidates[:2], res.candidates[2:4], res.candidates[4:]
    assert all(c.controller.rest_deflection == 0.0 for c in plain + rested)
    for r, g in zip(rested, gated, strict=True):
        assert g.controller.rest_deflection == pytest.approx(0.02 * b.fig8_v_1)
        assert dataclasses.replace(g.controller, rest_deflection=0.0) == r.controller
    for bad in (0.0, 1.0, float("inf")):
        with pytest.raises(ValueError, match="rest_deflections"):
            rf.tune(
                p, {"m_K": (0.9, 1.1)}, traj, rest_horizons=(0.5,), rest_deflections=(bad,), **kw
            )


def test_rest_deflection_is_validated_with_its_name_and_value() -> None:
    traj = rf.scenarios.paper(rf.Params.lab_rig())
    c = dataclasses.replace(rf.ControllerConfig.robust(), rest_horizon=35, rest_deflection=-1e-3)
    with pytest.raises(ValueError, match=r"rest_deflection.*-0\.001"):
        rf.simulate(traj, controller=c)


# ---- pinned box corners for both machines: the run files `benches/robustness.py` wrote ----

_DOCS = __import__("pathlib").Path(__file__).resolve().parents[1] / "docs" / "robustness"
_WORST = {"m_K": 2.0, "E": 0.9, "T_1y": 1.2, "T_1x": 1.1}
_NOMINAL = {"m_K": 1.0, "E": 1.0, "T_1y": 1.0, "T_1x": 1.0}
_LIGHT = {"m_K": 0.75, "E": 1.1, "T_1y": 1.2, "T_1x": 0.9}


@pytest.mark.parametrize(
    ("machine", "limits", "factors", "modes", "passes"),
    [
        ("lab_rig", "paper", _NOMINAL, 3, True),
        ("lab_rig", "paper", _LIGHT, 3, True),
        ("lab_rig", "paper", _WORST, 3, True),
        ("lab_rig", "paper", {"m_K": 2.0, "E": 0.9, "T_1y": 0.8, "T_1x": 1.1}, 3, True),
        # The held-out worst of docs/robustness.md (N = 6): the first move
        # just over 4 mm, later moves just over 2 mm.
        ("lab_rig", "paper", {"m_K": 2.0, "E": 0.9, "T_1y": 0.8, "T_1x": 1.1}, 6, False),
        # The industrial mast's former held-out worst: within its bounds now.
        (
            "industrial_mast",
            "industrial",
            {"m_K": 2.0, "E": 0.9, "T_1y": 1.2, "T_1x": 0.9},
            3,
            True,
        ),
        ("industrial_mast", "industrial", _NOMINAL, 3, True),
        ("industrial_mast", "industrial", _LIGHT, 3, True),
        ("industrial_mast", "industrial", _WORST, 3, True),
        ("industrial_mast", "industrial", _WORST, 6, True),
    ],
)
def test_pinned_corners(
    machine: str, limits: str, factors: dict[str, float], modes: int, passes: bool
) -> None:
    from rackfeeder.runconfig import load_run
    from rackfeeder.tuning import machine_scenarios
    from rackfeeder.tuning.study import RIG_PLANT

    run = load_run(_DOCS / f"{machine}.toml")
    p, c = run["params"], run["controller"]
    lim = getattr(rf.Limits, limits)()
    b = Bounds.for_machine(p, lim)
    plant = dataclasses.replace(RIG_PLANT, modes=modes)
    runs = evaluate(
        p, c, [factors], machine_scenarios(p, lim), [3], b, plant=plant, backend="serial"
    )
    assert all(r.verdict.bounded for r in runs)
    assert all(r.verdict.passes for r in runs) == passes, [r.verdict for r in runs]
    if not passes:
        # Over, but near the bounds (score at most 1.3).
        assert max(r.verdict.score for r in runs) < 1.3, [r.verdict for r in runs]


# ---- Fig. 8 over the box ----


def test_settling_time_of_an_exponential_decay() -> None:
    from rackfeeder.tuning.study import _settled_after

    t = np.arange(0.0, 3.0, 0.003)
    tau, v0, t_from = 0.2, 0.01, 0.5
    v = np.where(t < t_from, v0, v0 * np.exp(-(t - t_from) / tau))
    # |v| = 5 % of v0 at tau * ln(20) after t_from, to within a sample.
    assert _settled_after(t, v, t_from, 0.05 * v0) == pytest.approx(tau * math.log(20.0), abs=0.003)
    assert _settled_after(t, -v, t_from, 0.05 * v0) == pytest.approx(
        tau * math.log(20.0), abs=0.003
    )
    assert _settled_after(t, 0.0 * v, 0.0, 1e-3) == 0.0
    assert _settled_after(t, np.full_like(t, v0), t_from, 0.05 * v0) == math.inf


def test_disturbance_settling_is_the_fig8_run_of_each_point() -> None:
    from rackfeeder.tuning import RIG_PLANT, disturbance_settling

    p = rf.Params.lab_rig()
    c = rf.ControllerConfig.robust()
    pts = [_NOMINAL, _WORST]
    runs = disturbance_settling(p, c, pts, [4], duration=2.0, workers=1)
    assert [(r.factors, r.seed) for r in runs] == [(_NOMINAL, 4), (_WORST, 4)]
    # The nominal machine: row 3d damps the 10 mm deflection to 5 % within 0.5 s.
    assert runs[0].settling_time <= 0.5
    # The same run by hand.
    pp = p.replace(**{k: f * p.to_dict()[k] for k, f in _WORST.items()})
    rest = rf.plan_moves([(0.5, 0.5 * p.l)], dwell=3.0)
    plant = rf.PlantConfig(
        kind="truth", modes=3, noise=True, delay_steps=1, disturbance_v_1=0.01, disturbance_t_on=1.0
    )
    assert plant == dataclasses.replace(RIG_PLANT, disturbance_v_1=0.01, disturbance_t_on=1.0)
    r = rf.simulate(rest, params=p, plant_params=pp, controller=c, plant=plant, seed=4)
    late = np.nonzero((r.t >= 1.0) & (np.abs(r.v_1) >= 0.05 * 0.01))[0]
    assert runs[1].settling_time == pytest.approx(r.t[late[-1] + 1] - 1.0)


_ANNOUNCED_WORST = {"m_K": 2.0, "E": 0.9, "T_1y": 0.8, "T_1x": 1.1}


@pytest.mark.parametrize(
    ("machine", "limits", "factors", "modes", "announced", "passes"),
    [
        # N = 6 on the lab rig: bounded at the worst corners, the nominal machine passes.
        ("lab_rig", "paper", _NOMINAL, 6, False, True),
        ("lab_rig", "paper", _WORST, 6, False, False),
        # The payload announced (the adaptation's prior): 1.5 mm in every move.
        ("lab_rig", "paper", _NOMINAL, 3, True, True),
        # Light, stiff, slow drive: the first move's 1.6 mm (before any
        # estimate: the announced prior's weight does not change it) is over 1.5 mm.
        ("lab_rig", "paper", _LIGHT, 3, True, False),
        # A held-out worst corner of the announced case in docs/robustness.md
        # (first / later moves 1.61 / 1.38 mm; 1.64 / 1.65 mm with the
        # announced prior weighted as the unknown one).
        ("lab_rig", "paper", _ANNOUNCED_WORST, 3, True, False),
        ("industrial_mast", "industrial", _WORST, 3, True, True),
        # The corner where N = 6 diverged with row 3d and the earlier tune.
        ("industrial_mast", "industrial", _WORST, 6, False, True),
    ],
)
def test_pinned_corners_n6_and_announced(
    machine: str, limits: str, factors: dict[str, float], modes: int, announced: bool, passes: bool
) -> None:
    from rackfeeder.runconfig import load_run
    from rackfeeder.tuning import RIG_PLANT, machine_scenarios

    run = load_run(_DOCS / f"{machine}.toml")
    p, c = run["params"], run["controller"]
    lim = getattr(rf.Limits, limits)()
    b = Bounds.for_machine(p, lim)
    design = None
    if announced:
        c, design, b = payload_told(p, c, b)
    plant = dataclasses.replace(RIG_PLANT, modes=modes)
    scen = machine_scenarios(p, lim)
    runs = evaluate(p, c, [factors], scen, [3], b, plant=plant, backend="serial", design=design)
    assert all(r.verdict.bounded for r in runs)
    assert all(r.verdict.passes for r in runs) == passes, [r.verdict for r in runs]


def test_in_motion_joint_adaptation_at_pinned_lab_rig_corners() -> None:
    """The lab rig's run file (adaptation applied during the move, E estimated
    jointly with its prior at the nominal E, samples above kappa 0.8 left out,
    the m_K prior 1.2 x nominal: benches/adaptation_choice.py) against the same
    controller with the per-move m_K estimate only, at held-out
    corners of docs/robustness.md (paper scenario, noise seed 1, rig noise,
    one-sample delay): the worst corner's first move falls from about 12 mm
    to about 3.2 mm (bound 4 mm), and the model ends near the plant's m_K and E."""
    from pathlib import Path

    from rackfeeder.runconfig import load_run
    from rackfeeder.sweep.cases import scaled_params
    from rackfeeder.tuning.study import RIG_PLANT

    run = load_run(Path(__file__).resolve().parent.parent / "docs" / "robustness" / "lab_rig.toml")
    p, chosen = run["params"], run["controller"]
    assert chosen.adaptation.in_motion > 0 and chosen.adaptation.stiffness
    per_move = dataclasses.replace(
        chosen,
        adaptation=dataclasses.replace(
            chosen.adaptation, in_motion=0, stiffness=False, max_kappa=1.0
        ),
    )
    traj = rf.scenarios.paper(p)

    def sim(cfg: rf.ControllerConfig, factors: dict[str, float], modes: int) -> rf.SimResult:
        plant = scaled_params(p, "point", factors)
        pl = dataclasses.replace(RIG_PLANT, modes=modes)
        return rf.simulate(traj, params=p, controller=cfg, plant_params=plant, plant=pl, seed=1)

    worst = {"m_K": 2.0, "E": 0.9, "T_1y": 0.8, "T_1x": 1.1}
    plant = scaled_params(p, "point", worst)
    old, new = sim(per_move, worst, 3), sim(chosen, worst, 3)
    assert old.moves[0].max_abs_e_y > 10e-3
    assert new.moves[0].max_abs_e_y < 0.5 * old.moves[0].max_abs_e_y
    # Later moves 1.2-1.8 mm, within the 2 mm bound (E's prior at the nominal E).
    assert max(m.max_abs_e_y for m in new.moves[1:]) < 2.0e-3
    # At rest within 0.05 mm: the rest horizon only for a deflected beam
    # (rest_deflection). Ungated, the carriage drifts at rest after the in-move
    # estimates past the bound (measured 0.084 mm).
    assert chosen.rest_horizon > 0 and chosen.rest_deflection > 0
    assert max(m.max_abs_e_y_rest for m in new.moves) < 0.05e-3
    ungated = sim(dataclasses.replace(chosen, rest_deflection=0.0), worst, 3)
    assert 0.05e-3 < max(m.max_abs_e_y_rest for m in ungated.moves) < 0.12e-3
    assert new.m_K_model is not None and new.E_model is not None
    assert abs(new.m_K_model[-1] / plant.m_K - 1.0) < 0.1
    assert abs(new.E_model[-1] / plant.E - 1.0) < 0.1
    # The per-move estimate without E keeps E nominal (its m_K absorbs the error).
    assert old.E_model is not None and np.all(old.E_model == p.E)
    # The light, stiff, fast corner: the first move more than halved (5.9 -> 2.7 mm),
    # no move worse than the per-move estimate's worst.
    light = {"m_K": 0.75, "E": 1.1, "T_1y": 0.8, "T_1x": 0.9}
    a, b = sim(per_move, light, 3), sim(chosen, light, 3)
    assert b.moves[0].max_abs_e_y < 0.6 * a.moves[0].max_abs_e_y
    assert max(m.max_abs_e_y for m in b.moves) < max(m.max_abs_e_y for m in a.moves)


def test_payload_told_marks_the_payload_known_and_tightens_the_bounds() -> None:
    p = rf.Params.lab_rig()
    c = rf.ControllerConfig.robust()
    c = dataclasses.replace(
        c, adaptation=dataclasses.replace(c.adaptation, enabled=True, prior_factor=1.35)
    )
    b = Bounds.for_machine(p, rf.Limits.paper())
    told_c, design, told_b = payload_told(p, c, b)
    assert told_c.adaptation.payload_known and told_c.adaptation.enabled
    assert dataclasses.replace(told_c, adaptation=c.adaptation) == c
    heavy = p.replace(m_K=2.0 * p.m_K, E=0.9 * p.E)
    assert design(heavy) == p.replace(m_K=heavy.m_K)
    assert told_b.first_move == told_b.later_moves == pytest.approx(1.5e-3)
    assert told_b.rest == b.rest


def test_a_known_payload_starts_unshifted_and_its_weight_acts_only_when_told() -> None:
    """``payload_known`` (the study's announced case): the model starts on the
    design m_K, without the prior shift, bit for bit as with the shift off;
    ``announced_weight_factor`` changes nothing unless the payload is told."""
    from rackfeeder.tuning import RIG_PLANT

    p = rf.Params.lab_rig()
    base = rf.ControllerConfig.robust()
    traj = rf.plan_moves([(0.2, 0.3), (1.2, 1.1), (0.4, 0.6)], dwell=0.6)
    plant = p.replace(m_K=1.8 * p.m_K, E=0.92 * p.E)
    told = p.replace(m_K=plant.m_K)

    def run(design: rf.Params, **adaptation: object) -> rf.SimResult:
        ad = dataclasses.replace(
            base.adaptation, enabled=True, in_motion=3, stiffness=True, max_kappa=0.8, **adaptation
        )
        c = dataclasses.replace(base, adaptation=ad)
        return rf.simulate(traj, params=design, plant_params=plant, controller=c, plant=RIG_PLANT)

    known = run(told, payload_known=True, prior_factor=1.35)
    assert known.m_K_model is not None and known.m_K_model[0] == told.m_K
    unshifted = run(told, prior_factor=1.0)
    np.testing.assert_array_equal(known.u_y, unshifted.u_y)
    # Told, a heavier m_K prior keeps the model's m_K nearer the told value.
    heavy = run(told, payload_known=True, announced_weight_factor=30.0)
    assert heavy.m_K_model is not None
    swing = np.max(np.abs(known.m_K_model / told.m_K - 1.0))
    assert np.max(np.abs(heavy.m_K_model / told.m_K - 1.0)) < 0.5 * swing
    # Not told (the nominal design, payload unknown): the factor does nothing.
    np.testing.assert_array_equal(
        run(p, announced_weight_factor=30.0).u_y, run(p, announced_weight_factor=1.0).u_y
    )


def test_the_adaptations_prior_is_the_model_simulate_starts_on() -> None:
    p = rf.Params.lab_rig()
    base = rf.ControllerConfig.robust()
    ad = dataclasses.replace(base.adaptation, enabled=True, prior_factor=1.35)
    traj = rf.scenarios.paper(p)
    from rackfeeder.tuning import RIG_PLANT

    c = dataclasses.replace(base, adaptation=ad)
    r = rf.simulate(traj, params=p, controller=c, plant=RIG_PLANT, seed=1)
    assert r.m_K_model is not None
    assert r.m_K_model[0] == 1.35 * p.m_K
    # The plant is the nominal one: the first move's estimates bring the model
    # back (measured within 1.2 %).
    assert np.all(r.m_K_model[: int(1.0 / 0.003)] == 1.35 * p.m_K)
    assert abs(r.m_K_model[-1] / p.m_K - 1.0) < 0.03
    for field, value in [
        ("prior_factor", "0.3"),
        ("stiffness_prior_factor", "-1"),
        ("announced_weight_factor", "0.5"),
    ]:
        bad = dataclasses.replace(ad, **{field: float(value)})
        with pytest.raises(ValueError, match=f"adaptation.{field} = {value} "):
            rf.simulate(traj, params=p, controller=dataclasses.replace(base, adaptation=bad))


def test_tune_cli_names_a_malformed_list_flag(capsys: pytest.CaptureFixture[str]) -> None:
    from rackfeeder.cli import main

    for flag in ("--rest-horizons", "--rest-deflections"):
        assert main(["tune", flag, "0.5,abc", "--budget", "1"]) == 2
        err = capsys.readouterr().err
        assert flag in err and "'0.5,abc'" in err, err
