"""Identification (rf.identify, rf.experiments) on truth-plant data with sensor
noise, quantisation and delay, fixed seeds. The "machine" differs from the
nominal lab_rig in every free parameter; the payload case m_K in {6, 9, 12} kg
is 0 to +100 % of the nominal m_K."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import rackfeeder as rf
from rackfeeder import experiments as ex
from rackfeeder.cli import main
from rackfeeder.identify import LogError, NotIdentifiableError, modal_model

NOMINAL = rf.Params.lab_rig()
KAPPA_GRID = np.linspace(0.0, 1.0, 11)


def machine(m_K: float) -> rf.Params:
    """The true machine: drive lags, stiffness and damping off the nominal."""
    return NOMINAL.replace(
        m_K=m_K, T_1y=0.018, T_1x=0.028, E=0.95 * NOMINAL.E, k_d=1.25 * NOMINAL.k_d
    )


def experiment(truth: rf.Params, seed: int, **plant_kw: object) -> rf.identify.Log:
    plant = rf.Plant(truth, sensors=rf.SensorConfig(seed=seed), **plant_kw)  # type: ignore[arg-type]
    return ex.run(plant, ex.standard_design(NOMINAL))


_CACHE: dict[float, tuple[rf.Params, rf.identify.Log, rf.identify.Fit]] = {}


def payload_case(m_K: float) -> tuple[rf.Params, rf.identify.Log, rf.identify.Fit]:
    if m_K not in _CACHE:
        truth = machine(m_K)
        log = experiment(truth, seed=100 + int(m_K))
        _CACHE[m_K] = (truth, log, rf.identify.fit(log, nominal=NOMINAL))
    return _CACHE[m_K]


def rel(a: float, b: float) -> float:
    return abs(a / b - 1.0)


# ---- acceptance ---------------------------------------------------------------------------


@pytest.mark.parametrize("m_K", [6.0, 9.0, 12.0])
def test_acceptance_drive_lags_and_payload(m_K: float) -> None:
    truth, _, fit = payload_case(m_K)
    assert isinstance(fit.params, rf.Params)
    assert rel(fit.params.T_1y, truth.T_1y) < 0.02
    assert rel(fit.params.T_1x, truth.T_1x) < 0.02
    assert rel(fit.params.m_K, truth.m_K) < 0.05
    # The fixed parameters stay nominal; the free ones moved off it.
    assert fit.params.m_S == NOMINAL.m_S and fit.params.l == NOMINAL.l
    for k in fit.free:
        assert 0 < fit.stderr[k] < 0.05 * abs(getattr(fit.params, k))
    assert {lf.delay for lf in fit.lags.values()} == {1}


@pytest.mark.parametrize("m_K", [6.0, 9.0, 12.0])
def test_acceptance_first_mode_per_height_and_through_the_model(m_K: float) -> None:
    truth, _, fit = payload_case(m_K)
    assert len(fit.modal) == 5
    kappas = [e.kappa for e in fit.modal]
    assert min(kappas) < 0.01 and max(kappas) > 0.99
    # The per-height estimates from the free decays ...
    for e in fit.modal:
        f_true, z_true = modal_model(truth, e.kappa)
        assert rel(e.f, f_true) < 0.01
        assert rel(e.zeta, z_true) < 0.15
    # ... and the identified model over the whole beam.
    for kappa in KAPPA_GRID:
        f_true, z_true = modal_model(truth, kappa)
        f_id, z_id = modal_model(fit.params, kappa)
        assert rel(f_id, f_true) < 0.01, kappa
        assert rel(z_id, z_true) < 0.15, kappa
    assert fit.residuals["f_1"].shape == (5,)
    assert fit.residuals["y_S"].size > 10_000


def test_truth_plant_of_higher_order_and_delay_estimated_without_t_meas() -> None:
    truth = machine(10.0)
    log = experiment(truth, seed=7, modes=6)
    log = dataclasses.replace(log, t_meas=None)
    fit = rf.identify.fit(log, nominal=NOMINAL, free=["T_1y", "T_1x", "E", "k_d", "m_K"])
    assert [lf.delay_source for lf in fit.lags.values()] == ["estimated", "estimated"]
    assert {lf.delay for lf in fit.lags.values()} == {1}
    ssr = fit.lags["T_1y"].ssr_by_delay
    assert min(ssr, key=ssr.__getitem__) == 1 and ssr[0] > 3 * ssr[1] and ssr[2] > 3 * ssr[1]
    assert rel(fit.params.T_1y, truth.T_1y) < 0.02
    assert rel(fit.params.T_1x, truth.T_1x) < 0.02
    assert rel(fit.params.m_K, truth.m_K) < 0.05
    for e in fit.modal:  # model N = 3 against a N = 6 plant
        f_true, z_true = modal_model(truth, e.kappa, modes=6)
        assert rel(modal_model(fit.params, e.kappa)[0], f_true) < 0.01
        assert rel(modal_model(fit.params, e.kappa)[1], z_true) < 0.15


def test_delay_from_t_meas_and_deflection_excitation() -> None:
    truth = machine(6.0)
    plant = rf.Plant(truth, sensors=rf.SensorConfig(seed=3, delay_steps=2))
    log = ex.run(plant, ex.standard_design(NOMINAL, kappas=(0.0, 1.0), hold=4.0, excite="deflect"))
    fit = rf.identify.fit(log, nominal=NOMINAL, free=["T_1y", "m_K", "E"])
    assert fit.lags["T_1y"].delay == 2 and fit.lags["T_1y"].delay_source == "t_meas"
    assert rel(fit.params.T_1y, truth.T_1y) < 0.02
    assert rel(fit.params.m_K, truth.m_K) < 0.05
    assert fit.params.k_d == NOMINAL.k_d  # not free: stays nominal
    assert set(fit.stderr) == {"T_1y", "m_K", "E"}


# ---- report, log format, CLI --------------------------------------------------------------


def test_report_table_and_plots(tmp_path: Path) -> None:
    _, _, fit = payload_case(12.0)
    text = fit.report(plots=tmp_path / "plots")
    for k in ("T_1y", "T_1x", "E", "k_d", "m_K", "nominal", "identified", "stderr", "kappa"):
        assert k in text
    assert (tmp_path / "plots" / "identify_modes.png").stat().st_size > 0
    assert (tmp_path / "plots" / "identify_lags.png").stat().st_size > 0


def test_csv_round_trip_and_unknown_columns_ignored(tmp_path: Path) -> None:
    _, log, _ = payload_case(6.0)
    path = tmp_path / "log.csv"
    log.to_csv(path)
    back = rf.read_log(path)
    assert back.columns == ("t", "v_S", "v_K", "y_S", "x_K", "v_1_gauge", "t_meas", "segment")
    for c in log.columns:
        np.testing.assert_array_equal(back[c], log[c])
    # Daemon-style telemetry: more columns (also non-numeric), another order, comments.
    lines = path.read_text().splitlines()
    cols = lines[0].split(",")
    out = ["# rackfeederd telemetry", "mode,e_y," + ",".join(reversed(cols))]
    out += [f"run,0.0,{','.join(reversed(r.split(',')))}" for r in lines[1:400]]
    (tmp_path / "tele.csv").write_text("\n".join(out) + "\n")
    tele = rf.read_log(tmp_path / "tele.csv")
    assert len(tele) == 399 and "mode" not in tele.columns
    np.testing.assert_array_equal(tele.y_S, log.y_S[:399])
    # rackfeederd's telemetry names the bending signal v_1: accepted as v_1_gauge.
    (tmp_path / "d.csv").write_text("cycle,t,v_S,v_K,y_S,x_K,v_1,flags\n0,0,0,0,0,0.4,1e-5,0\n")
    assert rf.read_log(tmp_path / "d.csv").v_1_gauge[0] == 1e-5


def test_cli_identify_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    truth, log, _ = payload_case(9.0)
    log.to_csv(tmp_path / "log.csv")
    NOMINAL.to_toml(tmp_path / "rig.toml")
    out = tmp_path / "params.toml"
    rc = main(
        ["identify", str(tmp_path / "log.csv"), "--out", str(out), "--nominal",
         str(tmp_path / "rig.toml"), "--free", "T_1y,T_1x,E,k_d,m_K"]
    )  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    assert "m_K" in text and "identified" in text and str(out) in text
    p = rf.Params.from_toml(out)
    assert rel(p.m_K, truth.m_K) < 0.05 and rel(p.T_1y, truth.T_1y) < 0.02
    assert p.rho == NOMINAL.rho


def test_cli_reports_a_missing_column(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.csv").write_text("t,v_S,v_K,y_S,x_K\n0,0,0,0,0\n")
    rc = main(["identify", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "p.toml")])
    assert rc == 2
    assert "v_1_gauge" in capsys.readouterr().err
    assert not (tmp_path / "p.toml").exists()


# ---- errors -------------------------------------------------------------------------------


def test_missing_columns_are_named(tmp_path: Path) -> None:
    (tmp_path / "a.csv").write_text("t,v_S,y_S,x_K\n0,0,0,0\n")
    with pytest.raises(LogError, match="v_K, v_1_gauge"):
        rf.read_log(tmp_path / "a.csv")
    _, log, _ = payload_case(6.0)
    cols = {k: v for k, v in log.to_dict().items() if k != "x_K"}
    with pytest.raises(LogError, match="x_K"):
        rf.identify.fit(cols)
    assert issubclass(LogError, ValueError) and issubclass(NotIdentifiableError, ValueError)


def test_too_short_and_non_finite_logs(tmp_path: Path) -> None:
    _, log, _ = payload_case(6.0)
    d = log.to_dict()
    short = {k: v[:150] for k, v in d.items()}
    with pytest.raises(LogError, match="too short"):
        rf.identify.fit(short)
    bad = dict(d)
    bad["y_S"] = d["y_S"].copy()
    bad["y_S"][1234] = np.nan
    with pytest.raises(LogError, match=r"y_S .*row 1234"):
        rf.identify.fit(bad)
    bad = dict(d)
    bad["v_1_gauge"] = d["v_1_gauge"].copy()
    bad["v_1_gauge"][7] = np.inf
    with pytest.raises(LogError, match="v_1_gauge"):
        rf.identify.Log.from_mapping(bad)
    (tmp_path / "t.csv").write_text("t,v_S,v_K,y_S,x_K,v_1_gauge\n0,0,0,abc,0,0\n")
    with pytest.raises(LogError, match="y_S"):
        rf.read_log(tmp_path / "t.csv")
    (tmp_path / "e.csv").write_text("t,v_S,v_K,y_S,x_K,v_1_gauge\n0,0,0,,0,0\n")
    with pytest.raises(LogError, match="non-finite"):
        rf.read_log(tmp_path / "e.csv")


def _small(segments: list[ex.Segment], seed: int = 2) -> rf.identify.Log:
    plant = rf.Plant(NOMINAL, sensors=rf.SensorConfig(seed=seed))
    return ex.run(plant, ex.Design(tuple(segments), nominal=NOMINAL))


def test_unexcited_parameters_are_named() -> None:
    # The cage never moves: T_1x cannot be identified (T_1y can).
    log = _small([ex.Steps("y")])
    with pytest.raises(NotIdentifiableError, match="T_1x") as e:
        rf.identify.fit(log, free=["T_1y", "T_1x"])
    assert e.value.parameters == ("T_1x",)
    assert rf.identify.fit(log, free=["T_1y"]).params.T_1y == pytest.approx(0.02, rel=0.02)
    # Free decays near the foot only: E and k_d are determined, m_K is not.
    log = _small([ex.FreeDecay(0.0, hold=4.0), ex.FreeDecay(0.05, hold=4.0)])
    with pytest.raises(NotIdentifiableError, match="m_K") as e:
        rf.identify.fit(log, free=["E", "k_d", "m_K"])
    assert e.value.parameters == ("m_K",)
    # One height: two equations for three parameters.
    with pytest.raises(NotIdentifiableError, match="2 equations for 3"):
        rf.identify.fit(_small([ex.FreeDecay(1.0, hold=4.0)]), free=["E", "k_d", "m_K"])
    # The beam barely excited: no usable free decay.
    log = _small([ex.FreeDecay(0.5, hold=4.0, accel=1e-4), ex.FreeDecay(1.0, hold=4.0, accel=1e-4)])
    with pytest.raises(NotIdentifiableError, match="not excited") as e:
        rf.identify.fit(log, free=["E", "m_K"])
    assert e.value.parameters == ("E", "m_K")
    # E and I_zB only act as E I_zB.
    log = _small([ex.FreeDecay(0.0, hold=4.0), ex.FreeDecay(1.0, hold=4.0)])
    with pytest.raises(NotIdentifiableError, match="combination of E/I_zB"):
        rf.identify.fit(log, free=["E", "I_zB"])
    # m_S does not enter the clamped first mode at all.
    with pytest.raises(NotIdentifiableError, match="does not depend"):
        rf.identify.fit(log, free=["m_S"])


def test_invalid_free_names() -> None:
    _, log, _ = payload_case(6.0)
    with pytest.raises(ValueError, match="unknown parameter 'm_X'"):
        rf.identify.fit(log, free=["m_X"])
    with pytest.raises(ValueError, match="l cannot be identified"):
        rf.identify.fit(log, free=["l"])


# ---- building blocks ----------------------------------------------------------------------


def test_damped_sinusoid_fit_recovers_a_known_signal() -> None:
    rng = np.random.default_rng(0)
    ts, f, zeta = 0.003, 3.1, 0.004
    wn = 2 * math.pi * f
    t = np.arange(2000) * ts
    g = 1e-3 + 8e-3 * np.exp(-zeta * wn * t) * np.cos(wn * math.sqrt(1 - zeta**2) * t + 0.3)
    g += 20e-6 * rng.standard_normal(t.size)
    f_e, sf, z_e, sz, amp, rms, snr = rf.identify.fit_damped_sinusoid(t, g)
    assert abs(f_e - f) < 5 * sf and rel(f_e, f) < 1e-4
    assert abs(z_e - zeta) < 5 * sz and rel(z_e, zeta) < 0.02
    assert amp == pytest.approx(8e-3, rel=1e-3) and rms == pytest.approx(20e-6, rel=0.1)


def test_modal_model_is_the_truth_plants_model() -> None:
    p = machine(9.0)
    for kappa in (0.0, 0.3, 0.5, 1.0):
        f, zeta = modal_model(p, kappa)
        assert f == pytest.approx(rf.Plant(p).frequencies(kappa)[0], rel=1e-4)
        assert 0 < zeta < 0.02
    # The design model (printed eq. 5) agrees at the ends only.
    assert modal_model(p, 1.0, modes=1)[0] == pytest.approx(rf.model.first_mode(p, 1.0)[0])
    assert modal_model(p, 0.5, modes=1)[0] > 1.05 * rf.model.first_mode(p, 0.5)[0]
    # The energy-consistent design model is the N = 1 pencil at every height.
    for kappa in (0.0, 0.3, 0.5, 0.8, 1.0):
        f1, z1 = modal_model(p, kappa, modes=1)
        f_e, z_e = rf.model.first_mode(p, kappa, cage_inertia="energy")
        assert f1 == pytest.approx(f_e, rel=1e-10) and z1 == pytest.approx(z_e, rel=1e-8)


def test_designs_respect_the_limits_and_the_beam() -> None:
    d = ex.standard_design(NOMINAL)
    lim = d.limits
    segs = d.compile(0.45)
    v_S = np.concatenate([c.v_S for c in segs])
    v_K = np.concatenate([c.v_K for c in segs])
    assert np.abs(v_S).max() <= lim.v_y and np.abs(v_K).max() <= lim.v_x
    # Commanded velocity steps: the lag's peak acceleration |dv| / T_1 within the limit.
    assert np.abs(np.diff(v_S)).max() / NOMINAL.T_1y <= lim.a_y + 1e-9
    assert np.abs(np.diff(v_K)).max() / NOMINAL.T_1x <= lim.a_x + 1e-9
    x = 0.45 + d.ts * np.cumsum(v_K)
    assert x.min() >= 0 and x.max() <= NOMINAL.l
    assert 40 < d.duration() < 90
    with pytest.raises(ValueError, match="off the beam"):
        ex.Design((ex.Steps("x", amplitude=0.5, hold=4.0),), nominal=NOMINAL).compile(0.1)
    for bad in (math.nan, -0.1, NOMINAL.l + 0.1):
        with pytest.raises(ValueError, match="x_K0"):
            ex.standard_design(NOMINAL).compile(bad)


def test_concatenated_runs_and_an_unmodelled_drive_is_flagged() -> None:
    truth = machine(6.0)
    plant = rf.Plant(truth, sensors=rf.SensorConfig(seed=4))
    a = ex.run(plant, ex.Design((ex.Steps("y"),), nominal=NOMINAL))
    plant = rf.Plant(
        truth,
        sensors=rf.SensorConfig(seed=5),
        drive="second_order",
        drive_omega=60.0,
        drive_zeta=0.7,
    )
    b = ex.run(plant, ex.Design((ex.Steps("y"), ex.FreeDecay(0.3, hold=4.0)), nominal=NOMINAL))
    # Two runs in one file: t restarts, each run gets its own initial conditions.
    both = {c: np.concatenate([a[c], b[c]]) for c in a.columns}
    fit_a = rf.identify.fit(a, free=["T_1y"])
    fit_ab = rf.identify.fit(both, free=["T_1y"])
    assert rel(fit_a.params.T_1y, truth.T_1y) < 0.02
    assert fit_ab.lags["T_1y"].n == len(a) + len(b) - 2  # one delayed row per run
    # The second-order inner loop is not eq. (9): an equivalent lag and a note.
    fit_b = rf.identify.fit(b, free=["T_1y"])
    assert rel(fit_b.params.T_1y, 2 * 0.7 / 60.0) < 0.05
    assert any("may not be a first-order lag" in n for n in fit_b.notes)
    assert not any("first-order" in n for n in fit_a.notes + payload_case(6.0)[2].notes)
