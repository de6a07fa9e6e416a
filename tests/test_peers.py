"""The peer comparison: every horizontal law on the same Rust loop, tuned on a
training sample of the mismatch box and scored on held-out points."""

from __future__ import annotations

import csv
import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

import rackfeeder as rf
from rackfeeder import peers
from rackfeeder.compare import first_move

LAWS = ("mpc", "lqr_preview", "flatness", "feedforward_only")


@pytest.fixture(scope="module")
def short() -> rf.Trajectory:
    return first_move(rf.scenarios.paper(rf.Params.lab_rig()))


def test_held_out_points_are_not_training_points() -> None:
    train, test = peers.samples(rf.Params.lab_rig(), 3, 3)
    seen = {tuple(sorted(c.factors.items())) for c in train}
    assert not seen & {tuple(sorted(c.factors.items())) for c in test}
    assert {c.seed for c in train}.isdisjoint({c.seed for c in test})
    # The held-out points include the box's corners.
    assert sum(1 for c in test if c.seed == 1) == 8 + 3


def test_candidates_share_the_budget_and_change_only_their_law(short: rf.Trajectory) -> None:
    robust = rf.ControllerConfig.robust()
    for law in LAWS:
        cands = peers.candidates(law, 5)
        assert len(cands) == (1 if law == "feedforward_only" else 5)
        assert cands[0] == dataclasses.replace(robust, law=law)
        for c in cands:
            # The shared path: estimator, model, reference, vertical channel.
            for f in ("observer", "kalman", "cage_inertia", "reference", "K_R", "v_S_max"):
                assert getattr(c, f) == getattr(robust, f), (law, f)
        assert len(set(cands)) == len(cands)


def test_peer_rows_through_the_seam(short: rf.Trajectory, tmp_path: Path) -> None:
    tuned, rows = peers.run_peers(budget=2, n_train=2, n_test=0, scenario=short, laws=LAWS)
    assert [t.law for t in tuned] == list(LAWS)
    # The tuned MPC row is one of its candidates, scored on the training points;
    # rerunning a held-out case of it with rf.simulate gives the same move figures.
    mpc = tuned[0]
    assert mpc.controller in peers.candidates("mpc", 2)
    case = peers.samples(rf.Params.lab_rig(), 2, 0, short)[1][3]
    res = rf.simulate(
        short,
        params=case.design_params(),
        plant_params=case.resolved_plant_params(),
        controller=mpc.controller,
        plant=peers.PLANT,
        seed=case.seed,
    )
    mine = [r for r in rows if r["controller"] == "mpc" and r["case"] == case.case_id]
    assert [r["max_abs_e_y"] for r in mine] == [m.max_abs_e_y for m in res.moves]
    # 8 corners x 2 seeds x 1 move per law, no failures.
    assert len(rows) == len(LAWS) * 16 and not any(r.get("error") for r in rows)

    def median(law: str, key: str) -> float:
        return float(np.median([r[key] for r in rows if r["controller"] == law]))

    # Every feedback law removes the rest error the feedforward alone leaves.
    ff_rest = median("feedforward_only", "max_abs_e_y_rest")
    for law in LAWS[:3]:
        assert median(law, "max_abs_e_y_rest") < 0.2 * ff_rest, law

    report = peers.write_report(tmp_path, tuned, rows, "test")
    with (tmp_path / "results.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows)
    for col in ("controller", "case", "seed", "move", "max_abs_e_y", "settling_time"):
        assert col in table[0]
    text = report.read_text()
    if (tmp_path / "peers_e_y.png").exists():
        assert "![peers_e_y](peers_e_y.png)" in text
    for law in LAWS:
        assert f"| {law} |" in text


@pytest.mark.skipif(os.environ.get("RF_SLOW") != "1", reason="slow: set RF_SLOW=1")
def test_full_peer_comparison_on_the_paper_scenario(tmp_path: Path) -> None:
    """The default comparison (budget 8, 4 training, 8 corners + 4 held-out points,
    two seeds, the whole paper scenario): every feedback law beats the feedforward
    held out, and our MPC's worst max |e_y| is below every peer's worst."""
    tuned, rows = peers.run_peers()
    worst = {t.law: max(r["max_abs_e_y"] for r in rows if r["controller"] == t.law) for t in tuned}
    for law in LAWS[:3]:
        assert worst[law] < worst["feedforward_only"], worst
    assert worst["mpc"] <= min(worst[law] for law in LAWS[1:]), worst
    peers.write_report(tmp_path, tuned, rows, "test")


def test_a_lowered_limit_binds_for_every_row(short: rf.Trajectory) -> None:
    """The plan needs about 2 m/s; at 1.8 m/s every row is limited and none exceeds it."""
    tuned, rows = peers.run_peers(
        budget=1,
        n_train=1,
        n_test=0,
        scenario=short,
        v_S_max=1.8,
        laws=(*LAWS, "mpc_active_set"),
    )
    assert tuned[0].controller.u_max == 1.8 and tuned[0].controller.u_min == -1.8
    for t in tuned:
        assert t.controller.v_S_max == 1.8
        mine = [r for r in rows if r["controller"] == t.law]
        assert all(r["max_abs_u_y"] <= 1.8 for r in mine), t.law
        assert all(r["saturated"] > 0 for r in mine), t.law


def test_the_weak_observer_ablation_changes_only_the_observer() -> None:
    robust = rf.ControllerConfig.robust()
    for law in LAWS:
        weak = peers.candidates(law, 3, weak_observer=True)
        strong = peers.candidates(law, 3)
        assert [dataclasses.replace(c, observer=robust.observer) for c in weak] == strong
        assert all(c.observer == "kalman" for c in weak)


def test_the_hard_bounded_mpc_row_keeps_its_bounds_at_the_limit() -> None:
    for c in peers.candidates("mpc_active_set", 3, v_S_max=1.8):
        assert c.law == "mpc" and c.bounds == "active_set"
        assert (c.u_min, c.u_max, c.v_S_max) == (-1.8, 1.8, 1.8)
    c = peers.base_config("mpc_active_set")
    assert (c.u_min, c.u_max) == (-c.v_S_max, c.v_S_max)


def test_the_qp_mpc_row_tunes_its_own_knobs_and_keeps_the_limit(short: rf.Trajectory) -> None:
    """The QP-MPC row: tuned over the horizon and the LQR weights only, on the shared
    path; at a lowered limit that binds it never commands beyond it and removes the
    rest error the feedforward leaves."""
    robust = rf.ControllerConfig.robust()
    knobs = {"horizon", "lqr"}
    for c in peers.candidates("qp_mpc", 4):
        assert c.law == "qp_mpc"
        changed = {
            f.name for f in dataclasses.fields(c) if getattr(c, f.name) != getattr(robust, f.name)
        }
        assert changed <= knobs | {"law"}, changed
    # A corner of the box, held out, both laws at the lowered limit.
    case = peers.samples(rf.Params.lab_rig(), 1, 0, short)[1][0]
    res = {
        law: rf.simulate(
            short,
            params=case.design_params(),
            plant_params=case.resolved_plant_params(),
            controller=peers.base_config(law, v_S_max=1.8),
            plant=peers.PLANT,
            seed=case.seed,
        ).metrics
        for law in ("qp_mpc", "feedforward_only")
    }
    qp, ff = res["qp_mpc"], res["feedforward_only"]
    assert qp["max_abs_u_y"] <= 1.8 and ff["max_abs_u_y"] <= 1.8
    assert qp["max_abs_e_y_rest"] < 0.2 * ff["max_abs_e_y_rest"], (qp, ff)
