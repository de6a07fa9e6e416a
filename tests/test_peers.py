"""The peer comparison: every horizontal law on the same Rust loop, tuned on a
training sample of the mismatch box and scored on held-out points."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import statistics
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


def test_peer_rows_through_the_seam(short: rf.Trajectory, tmp_path: Path, direct_run) -> None:
    tuned, rows = peers.run_peers(budget=2, n_train=2, n_test=0, scenario=short, laws=LAWS)
    assert [t.law for t in tuned] == list(LAWS)
    # The tuned MPC row is one of its candidates, scored on the training points;
    # rerunning a held-out case of it with rf.simulate gives the same move figures.
    mpc = tuned[0]
    assert mpc.controller in peers.candidates("mpc", 2)
    case = peers.samples(rf.Params.lab_rig(), 2, 0, short)[1][3]
    res = direct_run(short, dataclasses.replace(case, controller=mpc.controller, plant=peers.PLANT))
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
    # The shaped row pays move time on every move and arrives within a millimetre.
    zvd = [r for r in rows if r["controller"] == "zvd"]
    assert zvd and all(r["added_time"] > 0.2 for r in zvd)
    assert max(r["max_abs_e_y_rest"] for r in zvd) < 1e-3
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


def test_the_zvd_row_is_a_pi_on_the_zvd_shaped_plan() -> None:
    robust = rf.ControllerConfig.robust()
    cands = peers.candidates("zvd", 4)
    assert cands[0] == dataclasses.replace(robust, law="flatness", shaper="zvd")
    for c in cands:
        assert (c.law, c.shaper, c.shaper_kappa, c.flatness.k_v1) == ("flatness", "zvd", "end", 0)
        for f in ("observer", "kalman", "cage_inertia", "reference", "K_R", "v_S_max"):
            assert getattr(c, f) == getattr(robust, f), f
    assert len({(c.flatness.k_p, c.flatness.k_i) for c in cands}) == 4


def test_shaping_move_time_compute_and_throughput(short: rf.Trajectory, tmp_path: Path) -> None:
    tuned, rows = peers.run_peers(
        budget=1, n_train=1, n_test=0, scenario=short, laws=("mpc", "zvd")
    )
    base = short.moves[0].duration
    for r in rows:
        assert r["time_to_settled"] == r["duration"] + r["settling_time"]
        if r["controller"] == "mpc":
            assert (r["duration"], r["added_time"]) == (base, 0.0)
        else:
            # Scored against its own shaped plan: longer by the shaper, at rest after it.
            assert r["added_time"] > 0.2
            assert r["duration"] == pytest.approx(base + r["added_time"])
            assert r["max_abs_e_y_rest"] < 1e-3
    test = peers.samples(rf.Params.lab_rig(), 1, 0, short)[1]
    times = peers.timings(tuned, test[0])
    for law in ("mpc", "zvd"):
        for part, _ in peers.TIMED:
            q = times[law][part]
            assert 0 < q["p50"] <= q["p99"] <= q["max"], (law, part)
    table = peers.summary_table(tuned, rows, times)
    assert "estimator [us] p50 / p99 / worst" in table and "move time [s]" in table
    # Throughput: a loose threshold admits every speed tried, a tight one none.
    loose = peers.throughput(tuned, test[:2], 1.0, speeds=(1.0, 1.5))
    assert [(t.law, t.speed) for t in loose] == [("mpc", 1.5), ("zvd", 1.5)]
    fast = peers.replanned(short, 1.5)
    assert fast.moves[0].duration == pytest.approx(base / 1.5)
    assert loose[0].move_time == pytest.approx(base / 1.5)
    tight = peers.throughput(tuned, test[:2], 1e-6, speeds=(1.0, 1.5))
    assert all(t.speed is None and t.move_time is None for t in tight)
    report = peers.write_report(
        tmp_path, tuned, rows, "test", times=times, speed=(loose, base)
    ).read_text()
    assert "| zvd | 1.50 |" in report


#: The reduced end-to-end run: the first move, 2 training points, the 8 corners
#: plus 1 interior point held out (x 2 seeds), budget 2, throughput at 5 mm.
REDUCED = ["--quick", "--budget", "2", "--train", "2", "--test", "1", "--throughput", "5"]


@pytest.fixture(scope="module")
def reduced_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from rackfeeder.cli import main

    out = tmp_path_factory.mktemp("peers")
    assert main(["compare", "--peers", *REDUCED, "--out", str(out)]) == 0
    return out


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _md_table(text: str, first_heading: str) -> tuple[list[str], list[list[str]]]:
    """The markdown table whose first heading is ``first_heading``: headings, rows of cells."""
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith(f"| {first_heading} |"))
    table = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        table.append([c.strip() for c in ln.strip().strip("|").split(" | ")])
    return table[0], table[2:]


def _figure(cell: str) -> float:
    return math.inf if cell == "never" else float(cell.strip("*"))


def test_compare_peers_end_to_end_on_a_reduced_box(reduced_run: Path) -> None:
    """`rackfeeder compare --peers` end to end: one results.csv row per controller x
    case x seed x move with the metric columns; report.md's median and worst are
    those of results.csv; no held-out point was trained on."""
    rows = _csv_rows(reduced_run / "results.csv")
    for col in (
        "controller",
        "case",
        "seed",
        "move",
        "max_abs_e_y",
        "rms_e_y",
        "max_abs_e_y_rest",
        "residual_v_1",
        "settling_time",
        "time_to_settled",
        "duration",
        "added_time",
        "max_abs_u_y",
        "saturated",
    ):
        assert col in rows[0], col
    keys = [(r["controller"], r["case"], r["seed"], r["move"]) for r in rows]
    assert len(set(keys)) == len(keys)
    # every law x (8 corners + 1 point) x 2 seeds x 1 move, none failed.
    assert {r["controller"] for r in rows} == set(peers.LAWS)
    assert len(rows) == len(peers.LAWS) * 18 and not any(r.get("error") for r in rows)

    heads, table = _md_table((reduced_run / "report.md").read_text(), "controller")
    assert [cells[0] for cells in table] == list(peers.LAWS)
    for key, heading, scale in peers.SUMMARY:
        col = heads.index(f"{heading} median / worst")
        for cells in table:
            mine = [float(r[key]) for r in rows if r["controller"] == cells[0]]
            shown = [_figure(x) for x in cells[col].split(" / ")]
            expect = [scale * statistics.median(mine), scale * max(mine)]
            assert shown == pytest.approx(expect, abs=5e-4, rel=0), (cells[0], key)

    report = json.loads((reduced_run / "report.json").read_text())
    budget = {r["law"]: r["candidates"] for r in report["laws"]}
    assert budget == {law: 1 if law == "feedforward_only" else 2 for law in peers.LAWS}
    trained = {tuple(sorted(t["factors"].items())) for t in report["train"]}
    assert len(trained) == 2 and {t["seed"] for t in report["train"]} == {0}
    held_out = {
        tuple(
            sorted((k.split(".", 1)[1], float(v)) for k, v in r.items() if k.startswith("factor."))
        )
        for r in rows
    }
    assert len(held_out) == 9 and not trained & held_out
    assert {r["seed"] for r in rows} == {"1", "2"}


def test_the_tables_are_generated_from_the_report(reduced_run: Path, tmp_path: Path) -> None:
    report = peers.load(reduced_run)
    table = peers.compact_table(report)
    assert "`rackfeeder compare --peers --quick --budget 2" in table and "--out DIR" in table
    assert "2 candidates per law (`feedforward_only`: 1, no knob)" in table
    heads, body = _md_table(table, "law")
    assert [c[0] for c in body] == [f"`{law}`" for law in peers.LAWS]
    assert [c[1] for c in body] == ["1" if law == "feedforward_only" else "2" for law in peers.LAWS]
    rows = _csv_rows(reduced_run / "results.csv")
    col = heads.index("max\\|e_y\\| [mm]")
    for cells in body:
        mine = [1e3 * float(r["max_abs_e_y"]) for r in rows if f"`{r['controller']}`" == cells[0]]
        shown = [_figure(x) for x in cells[col].split(" / ")]
        assert shown == pytest.approx([statistics.median(mine), max(mine)], rel=5e-3)

    # The blocks between the markers are replaced, and again the same (idempotent).
    doc = tmp_path / "doc.md"
    doc.write_text(
        "intro\n<!-- peers-table:begin -->\nold\n<!-- peers-table:end -->\nmiddle\n"
        "<!-- peers-throughput:begin -->\n<!-- peers-throughput:end -->\nend\n"
    )
    from rackfeeder.cli import main

    argv = ["compare", "--peers", "--out", str(reduced_run), "--tables-only"]
    assert main([*argv, "--write-tables", str(doc)]) == 0
    once = doc.read_text()
    assert once.startswith("intro\n<!-- peers-table:begin -->\n" + table + "<!-- peers-table:end")
    assert "\nold\n" not in once and "middle\n" in once and once.endswith("end\n")
    assert peers.throughput_block(report) in once and "| zvd | none within 5.0 mm |" in once
    peers.write_tables(report, [doc])
    assert doc.read_text() == once
    bare = tmp_path / "bare.md"
    bare.write_text("no markers\n")
    with pytest.raises(ValueError, match="bare.md: no table block"):
        peers.write_tables(report, [bare])
    bare.write_text("a\n<!-- peers-table:begin -->\nb\n")
    with pytest.raises(ValueError, match="bare.md:2: .* has no <!-- peers-table:end -->"):
        peers.write_tables(report, [bare])
    assert main([*argv, "--write-tables", str(bare)]) == 2
    # A tagged block holds another run's table; untagged blocks are left alone then.
    doc.write_text(once + "<!-- peers-summary.other:begin -->\n<!-- peers-summary.other:end -->\n")
    peers.write_tables(report, [doc], tag="other")
    assert doc.read_text() == (
        once + "<!-- peers-summary.other:begin -->\n"
        f"{peers.full_table(report)}<!-- peers-summary.other:end -->\n"
    )
    with pytest.raises(ValueError, match="no table block \\(<!-- peers-table.none:begin"):
        peers.write_tables(report, [doc], tag="none")
    with pytest.raises(ValueError, match="table tag 'a b'"):
        peers.write_tables(report, [doc], tag="a b")


def _block(path: Path, name: str) -> str:
    text = path.read_text()
    begin, end = f"<!-- {name}:begin -->\n", f"<!-- {name}:end -->"
    assert begin in text and end in text, (path, name)
    return text.split(begin, 1)[1].split(end, 1)[0]


def test_the_readme_and_docs_tables_have_the_generators_format(reduced_run: Path) -> None:
    """README.md and docs/comparison.md hold the generated blocks (their numbers come
    from the full run: `rackfeeder compare --peers --budget 24 --throughput 5 --out DIR
    --write-tables`): the generator's caption and columns, one row per law."""
    root = Path(__file__).resolve().parents[1]
    report = peers.load(reduced_run)
    docs = root / "docs" / "comparison.md"
    bounded = [peers.LAWS[0], "mpc_active_set", *peers.LAWS[1:]]
    for path, name, make, first, laws in (
        (root / "README.md", "peers-table", peers.compact_table, "law", peers.LAWS),
        (docs, "peers-summary", peers.full_table, "controller", peers.LAWS),
        (docs, "peers-throughput", peers.throughput_block, "controller", peers.LAWS),
        (docs, "peers-summary.bounds", peers.full_table, "controller", bounded),
        (docs, "peers-summary.weak", peers.full_table, "controller", peers.LAWS),
    ):
        stored, ours = _block(path, name), make(report)
        assert stored.startswith("`rackfeeder compare --peers --budget "), (path, name)
        assert "--quick" not in stored.split("\n", 1)[0], (path, name)
        heads, body = _md_table(stored, first)
        assert heads == _md_table(ours, first)[0], (path, name)
        assert [c[0].strip("`").split(" ")[0] for c in body] == list(laws), (path, name)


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
