"""rackfeederd telemetry from Python: rf.read_telemetry, rf.read_log and ``rackfeeder plot-log``.

The tests without a daemon binary write a small CSV in the documented format
(docs/daemon.md). The others run the built ``rackfeederd`` (found under
``$CARGO_TARGET_DIR`` or ``./target``, release or debug; set ``RACKFEEDERD``
to a binary to choose one) and are skipped if there is none: building it
here would be too slow for CI (``cargo build -p rackfeederd --release``).
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import rackfeeder as rf
from rackfeeder.cli import main
from rackfeeder.telemetry import (
    COLUMNS,
    ESTIMATE_COLUMNS,
    INT_COLUMNS,
    MODEL_COLUMNS,
    TelemetryError,
    decode_flags,
    plot_telemetry,
)

PLOTS = ("positions", "errors", "bending", "commands", "timing")


# ---- a hand-written telemetry file -------------------------------------------------------------


def _row(i: int, n: int) -> dict[str, object]:
    t = 0.003 * i
    tracking = i < n - 5
    y_d = 0.5 * (1 - math.cos(math.pi * i / n))
    return {
        "cycle": i, "t": t, "k": i if tracking else -1, "state": 1 if tracking else 4,
        "y_Kd": y_d, "x_Kd": 0.45, "y_K": y_d + 1e-4 * math.sin(i), "x_K": 0.45 + 1e-6 * i,
        "y_S": y_d - 1e-3, "v_1": 1e-3 * math.sin(0.3 * i), "v_S": 0.1 * math.sin(0.1 * i),
        "v_K": 0.0, "u_d": 0.1, "lateness_ns": 1000 + 17 * i, "compute_ns": 40_000 + 3 * i,
        "missed": 1 if i == 7 else 0, "flags": 256 if i == 7 else 0, "bad_run": 0,
        "mono_ns": 10**12 + 3_000_000 * i,
        "y_S_hat": y_d - 1e-3 if tracking else math.nan,
        "v_1_hat": 1e-3 * math.sin(0.3 * i) if tracking else math.nan,
        "y_S_dot_hat": 0.01 if tracking else math.nan,
        "v_1_dot_hat": -0.02 if tracking else math.nan,
        "m_K_model": 7.5 + (i > n // 2), "m_K_raw": math.nan if i <= n // 2 else 8.5,
        "E_model": 7e10, "adapt": int(i > n // 2), "T_1y_model": 0.02, "T_1x_model": 0.025,
    }  # fmt: skip


def _cell(v: object) -> str:
    # As the daemon writes them: integers plain, floats shortest round trip, NaN as "NaN".
    if isinstance(v, float):
        return "NaN" if math.isnan(v) else repr(v)
    return str(v)


def write_telemetry(path: Path, n: int = 60, columns: tuple[str, ...] = COLUMNS) -> list[dict]:
    rows = [_row(i, n) for i in range(n)]
    lines = [",".join(columns)] + [",".join(_cell(r[c]) for c in columns) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return rows


def test_read_telemetry_returns_every_documented_column(tmp_path: Path) -> None:
    rows = write_telemetry(tmp_path / "tel.csv")
    tel = rf.read_telemetry(tmp_path / "tel.csv")
    assert tuple(tel)[: len(COLUMNS)] == COLUMNS
    assert {"e_y", "e_x"} <= set(tel)
    for c in COLUMNS:
        assert tel[c].shape == (len(rows),), c
        assert tel[c].dtype == (np.int64 if c in INT_COLUMNS else np.float64), c
        want = np.array([r[c] for r in rows], dtype=tel[c].dtype)
        np.testing.assert_array_equal(tel[c], want, err_msg=c)  # bit-exact, NaN == NaN
    np.testing.assert_array_equal(tel["e_y"], tel["y_K"] - tel["y_Kd"])
    assert np.isnan(tel["v_1_hat"][-1]) and np.isfinite(tel["v_1_hat"][0])
    assert decode_flags(int(tel["flags"][7])) == ["deadline_miss"]


def test_read_log_reads_daemon_telemetry_for_identification(tmp_path: Path) -> None:
    rows = write_telemetry(tmp_path / "tel.csv")
    log = rf.read_log(tmp_path / "tel.csv")
    assert len(log) == len(rows)
    np.testing.assert_array_equal(log.v_1_gauge, [r["v_1"] for r in rows])
    np.testing.assert_array_equal(log.v_S, [r["v_S"] for r in rows])
    assert log.ts == pytest.approx(0.003)


def test_older_files_without_estimates_and_comments(tmp_path: Path) -> None:
    old = tuple(c for c in COLUMNS if c not in ESTIMATE_COLUMNS + MODEL_COLUMNS)
    write_telemetry(tmp_path / "old.csv", n=20, columns=old)
    text = (tmp_path / "old.csv").read_text()
    (tmp_path / "old.csv").write_text("# rackfeederd telemetry\n" + text)
    tel = rf.read_telemetry(tmp_path / "old.csv")
    assert tuple(tel)[: len(COLUMNS)] == COLUMNS
    absent = [c for c in ESTIMATE_COLUMNS + MODEL_COLUMNS if c != "adapt"]
    assert all(np.isnan(tel[c]).all() and tel[c].size == 20 for c in absent)
    np.testing.assert_array_equal(tel["adapt"], np.zeros(20, np.int64))
    assert tel["cycle"][-1] == 19


def test_bad_files_are_reported(tmp_path: Path) -> None:
    cols = tuple(c for c in COLUMNS if c != "v_S")
    write_telemetry(tmp_path / "a.csv", n=5, columns=cols)
    with pytest.raises(TelemetryError, match="missing column.*v_S"):
        rf.read_telemetry(tmp_path / "a.csv")
    write_telemetry(tmp_path / "b.csv", n=5)
    lines = (tmp_path / "b.csv").read_text().splitlines()
    f = lines[3].split(",")
    f[COLUMNS.index("y_K")] = "abc"
    lines[3] = ",".join(f)
    (tmp_path / "b.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(TelemetryError, match="row 4, column y_K"):
        rf.read_telemetry(tmp_path / "b.csv")
    (tmp_path / "c.csv").write_text("")
    with pytest.raises(TelemetryError, match="empty"):
        rf.read_telemetry(tmp_path / "c.csv")


def test_plot_log_writes_the_figures(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_telemetry(tmp_path / "run.csv")
    paths = plot_telemetry(tmp_path / "run.csv", tmp_path / "direct")
    assert [p.name for p in paths] == [f"telemetry_{k}.png" for k in PLOTS]
    assert all(p.stat().st_size > 10_000 for p in paths)
    rc = main(["plot-log", str(tmp_path / "run.csv"), "--out", str(tmp_path / "cli")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "60 cycles" in out and "1 deadline misses" in out
    for k in PLOTS:
        assert (tmp_path / "cli" / f"run_{k}.png").stat().st_size > 10_000


def test_plot_log_reports_a_bad_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "x.csv").write_text("t,v_S\n0,0\n")
    assert main(["plot-log", str(tmp_path / "x.csv"), "--out", str(tmp_path)]) == 2
    assert "missing column" in capsys.readouterr().err


# ---- the built daemon --------------------------------------------------------------------------


# The `daemon` fixture (the built rackfeederd, or skip) is in conftest.py.


# The configuration that tracks the realistic case: the truth plant (N = 3) with noisy rig
# sensors delayed by one sample, the modal Kalman observer, the energy-consistent model,
# M = 50, eta = 0.2; a short move.
WAYPOINTS = [(0.0, 0.45), (0.4, 0.6)]
REALISTIC_TOML = """
[trajectory]
source = "waypoints"
waypoints = [[0.0, 0.45], [0.4, 0.6]]
dwell = 0.3
[controller]
observer = "kalman_modal"
cage_inertia = "energy"
horizon = 50
eta = 0.2
[plant]
kind = "truth"
modes = 3
noise = true
delay_steps = 1
seed = 7
[telemetry]
path = "telemetry.csv"
"""


def _run_daemon(daemon: Path, cfg: Path) -> subprocess.CompletedProcess[str]:
    res = subprocess.run(
        [str(daemon), "--config", str(cfg), "--fast"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    header = (cfg.parent / "telemetry.csv").read_text().split("\n", 1)[0].split(",")
    if not set(ESTIMATE_COLUMNS) <= set(header):
        pytest.skip(f"{daemon} predates the estimate columns: rebuild it")
    return res


def test_daemon_telemetry_matches_rf_simulate(daemon: Path, tmp_path: Path) -> None:
    cfg = tmp_path / "daemon.toml"
    cfg.write_text(REALISTIC_TOML)
    res = _run_daemon(daemon, cfg)
    assert "stop reason: trajectory end" in res.stderr
    # The one list of columns: the daemon's header is rf.telemetry.COLUMNS.
    header = (tmp_path / "telemetry.csv").read_text().split("\n", 1)[0]
    assert tuple(header.split(",")) == COLUMNS
    tel = rf.read_telemetry(tmp_path / "telemetry.csv")
    traj = rf.plan_moves(WAYPOINTS, dwell=0.3)
    sim = rf.simulate(
        traj,
        controller=rf.ControllerConfig(
            observer="kalman_modal", cage_inertia="energy", horizon=50, eta=0.2
        ),
        plant=rf.PlantConfig(kind="truth", modes=3, noise=True, delay_steps=1),
        seed=7,
    )
    n = len(traj)
    assert len(tel["cycle"]) >= n
    np.testing.assert_array_equal(tel["k"][:n], np.arange(n))
    # The same Rust code in the same order: bit-identical.
    for col, ref in [
        ("v_S", sim.u_y), ("v_K", sim.u_x), ("u_d", sim.u_d), ("y_K", sim.y_K),
        ("x_K", sim.x_K), ("y_S", sim.y_S), ("v_1", sim.v_1), ("y_Kd", sim.y_Kd),
    ]:  # fmt: skip
        np.testing.assert_array_equal(tel[col][:n], ref, err_msg=col)
    # The design model: the lab rig's, unchanged (no adaptation, no lag estimate).
    lab = rf.Params.lab_rig()
    for col, want in [("m_K_model", lab.m_K), ("T_1y_model", lab.T_1y), ("T_1x_model", lab.T_1x)]:
        np.testing.assert_array_equal(tel[col], want, err_msg=col)
    # The estimate is there in every cycle, also after the move (the estimator
    # follows the machine outside a run).
    assert np.isfinite(tel["v_1_hat"]).all()
    assert np.max(np.abs(tel["y_S_hat"] - tel["y_S"])) < 5e-3
    # The identification reader takes the same file.
    log = rf.read_log(tmp_path / "telemetry.csv")
    np.testing.assert_array_equal(log.v_1_gauge, tel["v_1"])
    # And plot-log draws it.
    assert main(["plot-log", str(tmp_path / "telemetry.csv"), "--out", str(tmp_path / "p")]) == 0
    for k in PLOTS:
        assert (tmp_path / "p" / f"telemetry_{k}.png").stat().st_size > 10_000


def test_daemon_state_observer_estimates_are_the_measured_state(
    daemon: Path, tmp_path: Path
) -> None:
    cfg = tmp_path / "daemon.toml"
    cfg.write_text(
        '[trajectory]\nsource = "waypoints"\nwaypoints = [[0.0, 0.45], [0.4, 0.6]]\n'
        'dwell = 0.3\n[telemetry]\npath = "telemetry.csv"\n'
    )
    _run_daemon(daemon, cfg)
    tel = rf.read_telemetry(tmp_path / "telemetry.csv")
    on = tel["k"] >= 0
    # Ideal full-state sensors without delay: the controller sees the plant's state.
    np.testing.assert_array_equal(tel["y_S_hat"][on], tel["y_S"][on])
    np.testing.assert_array_equal(tel["v_1_hat"][on], tel["v_1"][on])
    assert np.max(np.abs(tel["e_y"][on])) < 5e-3


def test_daemon_plays_an_identification_experiment(daemon: Path, tmp_path: Path) -> None:
    """`rackfeeder experiment` -> rackfeederd plays the commands open loop (source =
    "commands") on the truth plant with m_K +25 % -> its telemetry is a log for
    rf.identify.fit, which recovers T_1y, T_1x and m_K."""
    from rackfeeder.cli import main

    p = rf.Params.lab_rig()
    cmds = tmp_path / "cmds.csv"
    assert main(["experiment", "--out", str(cmds), "--hold", "3"]) == 0
    design = rf.experiments.standard_design(p, hold=3.0)
    n = sum(c.v_S.size for c in design.compile(0.5 * p.l))
    cfg = tmp_path / "daemon.toml"
    cfg.write_text(
        f"""
[trajectory]
source = "commands"
csv = "cmds.csv"
start = [0.0, {0.5 * p.l}]
[plant]
kind = "truth"
modes = 3
[plant_params]
m_K = {1.25 * p.m_K}
[telemetry]
path = "telemetry.csv"
"""
    )
    res = subprocess.run(
        [str(daemon), "--config", str(cfg), "--fast"], capture_output=True, text=True, timeout=300
    )
    if res.returncode == 2 and "commands" in res.stderr:
        pytest.skip(f"{daemon} predates source = 'commands': rebuild it")
    assert res.returncode == 0, res.stderr
    assert "stop reason: trajectory end" in res.stderr
    tel = rf.read_telemetry(tmp_path / "telemetry.csv")
    played = tel["k"] >= 0
    assert played.sum() == n
    written = np.loadtxt(cmds, delimiter=",", skiprows=2)
    np.testing.assert_array_equal(tel["v_S"][played], written[:, 1])
    np.testing.assert_array_equal(tel["v_K"][played], written[:, 2])
    fit = rf.identify.fit(
        rf.read_log(tmp_path / "telemetry.csv"), nominal=p, free=["T_1y", "T_1x", "m_K"]
    )
    assert fit.params.m_K == pytest.approx(1.25 * p.m_K, rel=0.01)
    assert fit.params.T_1y == pytest.approx(p.T_1y, rel=0.01)
    assert fit.params.T_1x == pytest.approx(p.T_1x, rel=0.01)
