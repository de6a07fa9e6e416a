"""rf.sweep and the typed run result: cases, backends, table, Parquet, sweep files, CLI.

Most runs use the design-model plant on a short two-move trajectory so the
suite stays fast; determinism is checked across backends, worker counts and
chunk sizes.
"""

from __future__ import annotations

import dataclasses
import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

import rackfeeder as rf
from rackfeeder.cli import main
from rackfeeder.sweep import runfile

SHORT = [(0.0, 0.45), (0.5, 0.9), (0.0, 0.45)]


@pytest.fixture(scope="module")
def traj() -> rf.Trajectory:
    return rf.plan_moves(SHORT, dwell=0.6)


def _cases(traj: rf.Trajectory, n_samples: int = 3) -> list[rf.sweep.Case]:
    p = rf.Params.lab_rig()
    cases = rf.sweep.box(
        p,
        {"m_K": (0.75, 2.0), "E": (0.95, 1.05)},
        samples=n_samples,
        seed=7,
        seeds=2,
        plant=rf.PlantConfig(noise=True, delay_steps=1),
        scenario=traj,
    )
    # one case whose settings Rust rejects, one whose plant parameters are invalid
    bad_ctrl = rf.sweep.Case(len(cases), controller=rf.ControllerConfig(horizon=0), scenario=traj)
    bad_plant = rf.sweep.Case(len(cases) + 1, plant_params={"m_K": -1.0}, scenario=traj)
    return [*cases, bad_ctrl, bad_plant]


# ---- cases ----


def test_box_corners_then_samples_times_seeds(p: rf.Params) -> None:
    ranges = {"m_K": (0.75, 2.0), "E": (0.95, 1.05), "T_1y": (0.9, 1.1)}
    cases = rf.sweep.box(p, ranges, samples=5, seed=3, seeds=[0, 4])
    assert len(cases) == (2**3 + 5) * 2
    assert [c.case_id for c in cases] == list(range(len(cases)))
    assert [c.seed for c in cases[:4]] == [0, 4, 0, 4]
    corners = {tuple(c.factors.values()) for c in cases[:16]}
    assert corners == set(itertools.product(*ranges.values()))
    for c in cases[16:]:
        for k, (lo, hi) in ranges.items():
            assert lo <= c.factors[k] <= hi
    # the plant's parameters are the nominal ones times the factors; the design stays nominal
    c = cases[-1]
    pp = c.resolved_plant_params()
    for k, f in c.factors.items():
        assert getattr(pp, k) == pytest.approx(f * getattr(p, k), rel=1e-15)
    assert pp.m_S == p.m_S and c.design_params().to_dict() == p.to_dict()
    # the random points depend on the seed only
    again = rf.sweep.box(p, ranges, samples=5, seed=3, seeds=[0, 4])
    assert [c.factors for c in again] == [c.factors for c in cases]
    other = rf.sweep.box(p, ranges, samples=5, seed=4, corners=False)
    assert len(other) == 5 and other[0].factors != cases[16].factors


def test_grid_is_the_full_factorial_with_settings(p: rf.Params) -> None:
    cases = rf.sweep.grid(p, {"m_K": [0.8, 1.0, 1.25], "controller.horizon": [20, 35]}, seeds=3)
    assert len(cases) == 3 * 2 * 3
    assert {(c.factors["m_K"], c.controller.horizon) for c in cases} == set(
        itertools.product([0.8, 1.0, 1.25], [20, 35])
    )
    assert all(c.plant == rf.PlantConfig() for c in cases)


@pytest.mark.parametrize(
    ("ranges", "key"),
    [
        ({"m_X": (0.9, 1.1)}, "m_X"),
        ({"m_K": (2.0, 0.75)}, "m_K"),
        ({"E": (0.0, 1.0)}, "E"),
        ({"T_1y": (0.9, float("nan"))}, "T_1y"),
        ({"T_1x": "wide"}, "T_1x"),
        ({"m_K": (0.9,)}, "m_K"),
        ({}, "ranges"),
    ],
)
def test_bad_ranges_name_the_key(p: rf.Params, ranges: dict, key: str) -> None:
    with pytest.raises(ValueError, match=key):
        rf.sweep.box(p, ranges)


def test_bad_box_and_grid_arguments(p: rf.Params) -> None:
    with pytest.raises(ValueError, match="samples"):
        rf.sweep.box(p, {"m_K": (0.9, 1.1)}, samples=-1)
    with pytest.raises(ValueError, match="corners"):
        rf.sweep.box(p, {"m_K": (0.9, 1.1)}, corners=False)
    with pytest.raises(ValueError, match="seeds"):
        rf.sweep.box(p, {"m_K": (0.9, 1.1)}, seeds=[-1])
    with pytest.raises(ValueError, match="controller.nope"):
        rf.sweep.grid(p, {"controller.nope": [1, 2]})
    with pytest.raises(ValueError, match="m_K"):
        rf.sweep.grid(p, {"m_K": [1.0, -0.5]})
    with pytest.raises(ValueError, match="backend"):
        rf.sweep.run([], backend="threads")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="workers"):
        rf.sweep.run([], workers=0)


# ---- running: determinism, errors ----


@pytest.fixture(scope="module")
def serial_table(traj: rf.Trajectory):
    return rf.sweep.run(_cases(traj), backend="serial", progress=False)


def test_a_failing_case_is_reported_in_its_row(serial_table) -> None:
    rows = serial_table.to_pylist()
    assert [r["case_id"] for r in rows] == list(range(len(rows)))
    good, bad_ctrl, bad_plant = rows[:-2], rows[-2], rows[-1]
    assert all(r["error"] is None for r in good)
    assert all(r["max_abs_e_y_motion"] > 0 and len(r["moves"]) == 2 for r in good)
    assert "horizon" in bad_ctrl["error"] and bad_ctrl["max_abs_e_y_motion"] is None
    assert "m_K" in bad_plant["error"] and bad_plant["moves"] == []
    # the failed rows still carry their settings
    assert bad_ctrl["controller.horizon"] == 0


@pytest.mark.parametrize(("workers", "chunk"), [(1, None), (2, 1), (2, 3)])
def test_processes_give_the_serial_table(traj, serial_table, workers, chunk) -> None:
    table = rf.sweep.run(
        _cases(traj), backend="processes", workers=workers, chunk=chunk, progress=False
    )
    assert rf.sweep.tables_equal(table, serial_table)


def test_rows_match_a_direct_simulation(traj, serial_table, direct_run) -> None:
    case = _cases(traj)[5]
    res = direct_run(traj, case)
    row = serial_table.to_pylist()[5]
    assert {k: row[k] for k in rf.sweep.METRIC_COLUMNS} == dict(res.metrics)
    assert row["moves"] == [dataclasses.asdict(m) for m in res.moves]
    assert row["plant.noise"] is True and row["plant.delay_steps"] == 1
    assert row["plant_params.m_K"] == case.resolved_plant_params().m_K


def test_ray_gives_the_serial_table_for_200_runs(traj) -> None:
    pytest.importorskip("ray")
    cases = rf.sweep.box(
        rf.Params.lab_rig(),
        {"m_K": (0.75, 2.0), "E": (0.95, 1.05), "T_1y": (0.9, 1.1)},
        samples=42,
        seeds=4,
        plant=rf.PlantConfig(noise=True, delay_steps=1),
        scenario=traj,
    )
    assert len(cases) == 200
    serial = rf.sweep.run(cases, backend="serial", progress=False)
    on_ray = rf.sweep.run(cases, backend="ray", workers=2, progress=False)
    assert rf.sweep.tables_equal(on_ray, serial)


def test_ray_missing_says_what_to_install(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r"rackfeeder\[cluster\]"):
        rf.sweep.run([], backend="ray")


# ---- table, Parquet ----


def test_parquet_round_trip_keeps_table_and_settings(serial_table, tmp_path: Path) -> None:
    info = {"sweep_file_text": "[sweep]\nbox = {}", "bounds": {"max_abs_e_y_motion": 2e-3}}
    path = rf.sweep.write_parquet(serial_table, tmp_path / "s.parquet", info)
    back, got = rf.sweep.read_parquet(path)
    assert rf.sweep.tables_equal(back, serial_table)
    assert {k: got[k] for k in info} == info
    assert got["rackfeeder_version"] == rf.__version__
    assert "controller.horizon" in got["settings_columns"]
    assert "plant_params.m_K" in got["settings_columns"]
    assert "max_abs_e_y_motion" not in got["settings_columns"]
    row = back.to_pylist()[3]
    assert row["controller.v_S_max"] == rf.ControllerConfig().v_S_max
    assert row["factor.m_K"] == serial_table.to_pylist()[3]["factor.m_K"]


def test_moves_table_has_one_row_per_move(serial_table) -> None:
    mt = rf.sweep.moves_table(serial_table)
    n_moves = sum(len(m) for m in serial_table.column("moves").to_pylist())
    assert mt.num_rows == n_moves
    assert {"case_id", "seed", "move", "factor.m_K", "settling_time"} <= set(mt.column_names)


# ---- per-move metrics against numpy on the signals ----


def test_per_move_metrics_match_numpy_on_the_signals(p: rf.Params) -> None:
    traj = rf.plan_moves([(0.0, 0.45), (1.0, 1.2), (1.0, 1.2), (0.2, 0.6)], dwell=1.0)
    res = rf.simulate(
        traj,
        params=p,
        plant_params=p.replace(m_K=1.3 * p.m_K),
        plant=rf.PlantConfig(noise=True, delay_steps=1),
        seed=3,
    )
    lookahead = rf.ControllerConfig().horizon * traj.ts
    moves = [m for m in traj.moves if m.duration > 0]
    assert len(moves) == 2 and len(res.moves) == 2
    assert [m.index for m in res.moves] == [0, 2]
    t, e = res.t, np.abs(res.e_y)
    for j, (mv, got) in enumerate(zip(moves, res.moves, strict=True)):
        nxt = moves[j + 1].t_start if j + 1 < len(moves) else np.inf
        seg = (t >= mv.t_start) & (t < nxt)
        inside = (t >= mv.t_start) & (t < mv.t_end)
        rest = (t >= mv.t_end + 0.5) & (t < nxt)
        window = (t >= mv.t_end) & (t < nxt - lookahead)
        assert got.duration == mv.duration
        assert got.max_abs_e_y == pytest.approx(e[inside].max(), rel=1e-12)
        assert got.rms_e_y == pytest.approx(np.sqrt(np.mean(e[inside] ** 2)), rel=1e-12)
        assert got.max_abs_e_y_rest == pytest.approx(e[rest].max(), rel=1e-12)
        assert got.residual_v_1 == pytest.approx(np.abs(res.v_1[rest]).max(), rel=1e-12)
        assert got.max_abs_e_x == pytest.approx(np.abs(res.e_x[seg]).max(), rel=1e-12)
        assert got.max_abs_u_y == pytest.approx(np.abs(res.u_y[seg]).max(), rel=1e-12)
        assert got.max_abs_u_x == pytest.approx(np.abs(res.u_x[seg]).max(), rel=1e-12)
        # settling: the first sample after arrival from which |e_y| < 0.1 mm to the window's end
        tw, ew = t[window], e[window]
        outside = np.nonzero(ew >= 1e-4)[0]
        if outside.size == 0:
            expected = 0.0
        elif outside[-1] == tw.size - 1:
            expected = np.inf
        else:
            expected = tw[outside[-1] + 1] - mv.t_end
        assert got.settling_time == pytest.approx(expected, abs=1e-12)
    # this mismatched, noisy case takes time to settle after the first move
    assert res.moves[0].settling_time > 0


def test_rust_metrics_of_python_signals_equal_the_run_metrics(p: rf.Params, traj) -> None:
    res = rf.simulate(traj, params=p, plant_params=p.replace(E=0.9 * p.E))
    lookahead = rf.ControllerConfig().horizon * traj.ts
    m, moves = rf._rackfeeder._metrics(
        traj, res.t, res.y_K, res.y_Kd, res.x_K, res.x_Kd, res.v_1, res.u_y, res.u_x, lookahead
    )
    assert m == dict(res.metrics)
    assert [rf.MoveMetrics(**d) for d in moves] == list(res.moves)
    with pytest.raises(ValueError, match="y_K has 2 samples"):
        rf._rackfeeder._metrics(traj, res.t, res.y_K[:2], res.y_Kd, res.x_K, res.x_Kd,
                                res.v_1, res.u_y, res.u_x, lookahead)  # fmt: skip


# ---- the typed result ----


def test_metrics_are_typed_and_keep_mapping_access(p: rf.Params, traj) -> None:
    res = rf.simulate(traj, params=p)
    m = res.metrics
    assert isinstance(m, rf.Metrics)
    assert m["max_abs_e_y_motion"] == m.max_abs_e_y_motion
    assert dict(m) == {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}
    with pytest.raises(KeyError):
        m["nope"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.rms_e_y = 0.0  # type: ignore[misc]
    # the run's maxima are the maxima over its moves where the sets coincide
    assert m.max_abs_u_y == pytest.approx(max(mv.max_abs_u_y for mv in res.moves))


def test_to_pandas_and_plot(p: rf.Params, traj) -> None:
    pd = pytest.importorskip("pandas")
    res = rf.simulate(traj, params=p)
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame) and df.index.name == "t"
    assert len(df) == len(res.t)
    np.testing.assert_array_equal(df["e_y"].to_numpy(), res.e_y)
    assert list(res.moves_to_pandas()["index"]) == [m.index for m in res.moves]
    import matplotlib

    matplotlib.use("Agg")
    fig = res.plot()
    assert len(fig.axes) == 4


def test_to_pandas_without_pandas_says_so(monkeypatch, p: rf.Params, traj) -> None:
    res = rf.simulate(traj, params=p)
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="pip install pandas"):
        res.to_pandas()


# ---- sweep files and the CLI ----

SWEEP_FILE = """
[trajectory]
source = "waypoints"
waypoints = [[0.0, 0.45], [0.5, 0.9], [0.0, 0.45]]
dwell = 0.6

[plant]
noise = true

[sweep]
box = { m_K = [0.75, 2.0], E = [0.95, 1.05] }
samples = 2
seeds = 2
backend = "serial"

[sweep.bounds]
max_abs_e_y_motion = 2.0e-3
"""


def test_sweep_file_builds_the_cases_of_box(tmp_path: Path, p: rf.Params) -> None:
    f = tmp_path / "s.toml"
    f.write_text(SWEEP_FILE)
    spec = runfile.load(f)
    assert len(spec.cases) == (4 + 2) * 2
    assert spec.backend == "serial" and spec.heatmap == ["m_K", "E"]
    assert spec.bounds == {"max_abs_e_y_motion": 2e-3}
    assert all(c.plant.noise for c in spec.cases)
    direct = rf.sweep.box(p, {"m_K": (0.75, 2.0), "E": (0.95, 1.05)}, samples=2, seeds=2)
    assert [c.factors for c in spec.cases] == [c.factors for c in direct]


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (('backend = "serial"', "bogus = 1"), "bogus"),
        (('backend = "serial"', 'backend = "threads"'), "backend"),
        (("samples = 2", "samples = -2"), "samples"),
        (("seeds = 2", 'seeds = "many"'), "seeds"),
        (("m_K = [0.75, 2.0]", "m_K = [2.0, 0.75]"), "m_K"),
        (("m_K = [0.75, 2.0]", "m_Q = [0.75, 2.0]"), "m_Q"),
        (("max_abs_e_y_motion = 2.0e-3", "max_e = 2.0e-3"), "max_e"),
        (("max_abs_e_y_motion = 2.0e-3", "max_abs_e_y_motion = -1"), "max_abs_e_y_motion"),
        (('backend = "serial"', 'heatmap = ["m_K", "T_1x"]'), "heatmap"),
        (("box = {", "grid = { m_K = [1.0] }\nbox = {"), "box"),
        (("[plant]", "[plant]\nnoize = true"), "noize"),
    ],
)
def test_bad_sweep_file_names_the_key(tmp_path: Path, change: tuple[str, str], key: str) -> None:
    f = tmp_path / "bad.toml"
    assert change[0] in SWEEP_FILE
    f.write_text(SWEEP_FILE.replace(change[0], change[1], 1))
    with pytest.raises(ValueError, match=key):
        runfile.load(f)


def test_a_run_file_without_sweep_section_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "run.toml"
    f.write_text("[plant]\nnoise = true\n")
    with pytest.raises(ValueError, match=r"\[sweep\]"):
        runfile.load(f)


def test_cli_writes_table_summary_and_figures(tmp_path: Path, capsys) -> None:
    f = tmp_path / "s.toml"
    f.write_text(SWEEP_FILE)
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--no-progress"]) == 0
    for name in ("sweep.parquet", "summary.md", "heatmap.png", "histogram.png"):
        assert (out / name).stat().st_size > 0, name
    table, info = rf.sweep.read_parquet(out / "sweep.parquet")
    assert table.num_rows == 12 and info["sweep_file_text"] == SWEEP_FILE
    text = (out / "summary.md").read_text()
    ok = np.array(table.column("max_abs_e_y_motion").to_pylist()) <= 2e-3
    assert (
        f"Pass fraction (max_abs_e_y_motion <= 0.002; a failed case fails): {ok.mean():.3f}" in text
    )
    worst = int(np.argmax(table.column("max_abs_e_y_motion").to_pylist()))
    assert f"Worst case by max_abs_e_y_motion: case {worst} " in text
    # a bad file is an error message, not a traceback
    f.write_text(SWEEP_FILE.replace("samples = 2", "samples = -2"))
    assert main(["sweep", str(f), "--out", str(out)]) == 2
    assert "samples" in capsys.readouterr().err


def test_flatten_names_nested_settings_by_path() -> None:
    from rackfeeder.sweep.table import flatten

    got = flatten("plant", {"noise": True, "sensors": {"sigma": (1.0, 2.0), "delay": 1}})
    assert got == {"plant.noise": True, "plant.sensors.sigma": [1.0, 2.0], "plant.sensors.delay": 1}


def test_chunks_hold_many_runs_but_keep_every_worker_busy() -> None:
    from rackfeeder.sweep.runner import MAX_CHUNK, MIN_TASK_SECONDS, chunk_size

    assert chunk_size(200, 2) == 25  # four tasks per worker
    assert chunk_size(10, 64) == 1
    # fast runs: at least MIN_TASK_SECONDS of work per task, capped
    assert chunk_size(10, 64, seconds_per_case=0.1) == int(np.ceil(MIN_TASK_SECONDS / 0.1))
    assert chunk_size(200, 2, seconds_per_case=1e-4) == MAX_CHUNK
