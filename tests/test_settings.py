"""The settings schema on its three surfaces: the Python dataclasses, the daemon's TOML and
the Rust types agree field for field, default for default and spelling for spelling."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import typing
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rackfeeder as rf
from rackfeeder._rackfeeder import _load_run_config, _settings_schema
from rackfeeder.runconfig import load_run, run_from_toml

SCHEMA = _settings_schema()
SURFACES = [
    ("controller", rf.ControllerConfig),
    ("kalman", rf.KalmanTuning),
    ("lqr", rf.LqrTuning),
    ("flatness", rf.FlatnessTuning),
    ("qp_mpc", rf.QpMpcTuning),
    ("plant", rf.PlantConfig),
    ("sensors", rf.SensorConfig),
]


def _literals(tp: Any) -> list[str] | None:
    """The strings of a Literal[...] annotation (or None)."""
    if typing.get_origin(tp) is typing.Literal:
        return list(typing.get_args(tp))
    return None


@pytest.mark.parametrize(("section", "cls"), SURFACES)
def test_python_fields_and_defaults_are_the_rust_schema(section: str, cls: type) -> None:
    rust = SCHEMA[section]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    assert set(fields) == set(rust), f"only in Python: {set(fields) - set(rust)}; " + (
        f"only in Rust: {set(rust) - set(fields)}"
    )
    default = cls()
    for name, value in rust.items():
        mine = getattr(default, name)
        if dataclasses.is_dataclass(mine):
            assert dataclasses.asdict(mine) == value, name  # type: ignore[arg-type]
        elif isinstance(mine, tuple):
            assert list(mine) == value, name
        else:
            assert mine == value and type(mine) is type(value), (name, mine, value)


def test_every_choice_is_spelled_as_in_rust() -> None:
    hints = {s: typing.get_type_hints(c) for s, c in SURFACES}
    for key, names in SCHEMA["choices"].items():
        section, field = key.split(".")
        if field == "preset":
            preset = typing.get_type_hints(rf.ControllerConfig.preset)["name"]
            assert _literals(preset) == names
            continue
        assert _literals(hints[section][field]) == names, key
    # And no Python Literal without a Rust choice.
    for section, h in hints.items():
        for field, tp in h.items():
            if _literals(tp) is not None:
                assert f"{section}.{field}" in SCHEMA["choices"], (section, field)


def test_plant_takes_one_sensor_settings_object() -> None:
    p = rf.Params.lab_rig()
    quiet = rf.Plant(p, sensors=rf.SensorConfig.ideal(delay_steps=0), x_K=0.9)
    as_dict = rf.Plant(p, sensors=dataclasses.asdict(rf.SensorConfig.ideal(2)), x_K=0.9)
    assert quiet.delay_steps == 0 and as_dict.delay_steps == 2
    m = quiet.step(0.1, 0.0)
    assert m.y_S == quiet.state["y_S"]  # ideal: exact, no quantisation
    assert rf.Plant(p).delay_steps == rf.SensorConfig().delay_steps == 1
    with pytest.raises(ValueError, match="carriage"):
        rf.Plant(p, sensors={"carriage": {"sigma": 1e-6}})
    with pytest.raises(ValueError, match="delay_step"):
        rf.Plant(p, sensors={"delay_step": 1})
    with pytest.raises(TypeError, match="SensorConfig"):
        rf.Plant(p, sensors=3)


def test_the_presets_come_from_rust() -> None:
    assert rf.ControllerConfig.paper() == rf.ControllerConfig()
    r = rf.ControllerConfig.robust()
    assert (r.horizon, r.eta, r.mu) == (50, 0.5, 1e-5)
    assert (r.observer, r.cage_inertia, r.reference) == ("kalman_modal", "energy", "blended")
    assert r.kalman == rf.KalmanTuning()
    with pytest.raises(ValueError, match="fast"):
        rf.ControllerConfig.preset("fast")  # type: ignore[arg-type]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"'
    return str(v)


def _table(name: str, d: dict[str, Any]) -> str:
    lines, subs = [f"[{name}]"], []
    for k, v in d.items():
        if isinstance(v, dict):
            subs.append(_table(f"{name}.{k}", v))
        elif v is not None:
            lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines + subs) + "\n"


def test_every_field_reaches_the_daemon_toml_and_back(tmp_path: Path) -> None:
    """Non-default values in every field, written as the daemon's TOML and read by the
    daemon's parser: the same dataclasses come back."""
    ctrl = dataclasses.replace(
        rf.ControllerConfig.robust(),
        horizon=40, mu=1e-6, eta=0.7, armijo=True, iterations=2, u_min=-2.9, u_max=2.9,
        penalty_weight=2.0, law="lqr_preview", scheduling="planned", discretization="zoh",
        warm_start="shift", observer="kalman", delay_steps=2, K_R=15.0, v_S_max=2.9,
        v_K_max=2.4, kalman=dataclasses.replace(rf.KalmanTuning(), q_d=0.07, r_v_1=3e-5),
        lqr=rf.LqrTuning(q_v_1=2e6, r=50.0, kappa_points=21),
        flatness=rf.FlatnessTuning(k_p=7.0, k_i=3.0, k_v1=0.2),
        qp_mpc=rf.QpMpcTuning(tol_feas=1e-7, max_iter=30),
    )  # fmt: skip
    plant = rf.PlantConfig(
        kind="truth", modes=2, substeps=12, noise=True, sigma=(1e-6,) * 6, quantum=(2e-6,) * 6,
        delay_steps=2, seed=9, disturbance_v_1=1e-3, disturbance_t_on=float("inf"),
        payload_waypoint=1, payload_m_K=7.0, payload_scheduled=False,
    )  # fmt: skip
    f = tmp_path / "run.toml"
    f.write_text(
        '[trajectory]\nsource = "waypoints"\nwaypoints = [[0.0, 0.45], [0.4, 0.6]]\n'
        + _table("controller", dataclasses.asdict(ctrl))
        + _table("plant", dataclasses.asdict(plant))
    )
    run = load_run(f)
    assert run["controller"] == ctrl
    assert run["plant"] == plant
    # A preset with overrides, in TOML as in Python.
    f.write_text('[controller]\npreset = "robust"\neta = 0.3\n')
    assert load_run(f)["controller"] == dataclasses.replace(rf.ControllerConfig.robust(), eta=0.3)


def test_errors_name_the_field_and_the_value(tmp_path: Path) -> None:
    traj = rf.plan_moves([(0.0, 0.45), (0.2, 0.45)], dwell=0.1)
    for kw, needle in [
        ({"reference": "inverse"}, "reference"),
        ({"observer": "none"}, "observer"),
        ({"horizon": 0}, "horizon"),
        ({"eta": 2.0}, "eta"),
        ({"kalman": rf.KalmanTuning(q_d=-1.0)}, "kalman.q_d"),
    ]:
        with pytest.raises(ValueError, match=needle):
            rf.simulate(traj, controller=rf.ControllerConfig(**kw))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="payload_m_K"):
        rf.simulate(traj, plant=rf.PlantConfig(payload_m_K=7.0))
    f = tmp_path / "bad.toml"
    f.write_text("[controller]\nhorizon = 35\nthis is not toml SECRET\n")
    with pytest.raises(ValueError, match=r"bad\.toml:3:") as e:
        _load_run_config(str(f))
    assert "SECRET" not in str(e.value)
    f.write_text('[trajectory]\nsource = "commands"\ncsv = "c.csv"\n')
    with pytest.raises(ValueError, match="commands"):
        run_from_toml(f)


def test_simulate_config_runs_what_the_daemon_sim_backend_runs(
    daemon: Path, tmp_path: Path
) -> None:
    """One run file, both ways: ``rackfeeder simulate --config`` and ``rackfeederd --fast``
    give the same signals bit for bit."""
    cfg = tmp_path / "run.toml"
    cfg.write_text(
        '[plant_params]\nm_K = 7.5\n[trajectory]\nsource = "waypoints"\n'
        "waypoints = [[0.0, 0.45], [0.4, 0.6]]\ndwell = 0.3\n"
        '[controller]\npreset = "robust"\n[plant]\nkind = "truth"\nmodes = 3\nnoise = true\n'
        'delay_steps = 1\nseed = 3\n[telemetry]\npath = "telemetry.csv"\n'
    )
    res = subprocess.run(
        [str(daemon), "--config", str(cfg), "--fast"], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    tel = rf.read_telemetry(tmp_path / "telemetry.csv")
    sim = run_from_toml(cfg)
    n = sim.t.size
    np.testing.assert_array_equal(tel["k"][:n], np.arange(n))
    for col, ref in [("v_S", sim.u_y), ("v_K", sim.u_x), ("y_K", sim.y_K), ("v_1", sim.v_1)]:
        np.testing.assert_array_equal(tel[col][:n], ref, err_msg=col)


def test_the_example_run_file_runs(capsys: pytest.CaptureFixture[str]) -> None:
    from rackfeeder.cli import main

    example = Path(__file__).resolve().parent.parent / "examples" / "run.toml"
    r = run_from_toml(example)
    assert 0 < r.metrics["max_abs_e_y_motion"] < 5e-3
    assert main(["simulate", "--config", str(example)]) == 0
    assert f"{1e3 * r.metrics['max_abs_e_y_motion']:.4f}" in capsys.readouterr().out
