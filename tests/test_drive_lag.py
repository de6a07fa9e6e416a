"""The online drive-lag estimate through Python: settings, the model's lags in
SimResult, and a pinned box corner of docs/robustness.md (tuned lab-rig
configuration, truth plant N = 3, rig noise, one-sample delay)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import rackfeeder as rf
from rackfeeder.runconfig import load_run
from rackfeeder.sweep.cases import scaled_params
from rackfeeder.tuning.study import RIG_PLANT

_TUNED = Path(__file__).resolve().parent.parent / "docs" / "robustness" / "lab_rig.toml"


def _runs(factors: dict[str, float], seed: int) -> tuple[rf.Params, rf.Params, list[rf.SimResult]]:
    """The plant at ``factors``; the runs without the estimate, with it, and
    with the plant's exact lags told from the start."""
    run = load_run(_TUNED)
    p, tuned = run["params"], run["controller"]
    plant = scaled_params(p, "point", factors)
    traj = rf.scenarios.mixed(p, y_long=3.0)
    on = dataclasses.replace(tuned, drive_lag=rf.DriveLagSettings(enabled=True))
    told = p.replace(T_1y=plant.T_1y, T_1x=plant.T_1x)
    kw = {"plant_params": plant, "plant": RIG_PLANT, "seed": seed}
    runs = [
        rf.simulate(traj, params=p, controller=tuned, **kw),
        rf.simulate(traj, params=p, controller=on, **kw),
        rf.simulate(traj, params=told, controller=tuned, **kw),
    ]
    return p, plant, runs


def _later(r: rf.SimResult, key: str) -> float:
    return max(getattr(m, key) for m in r.moves[1:])


@pytest.mark.parametrize(
    "factors",
    [
        {"m_K": 2.0, "E": 0.9, "T_1y": 0.8, "T_1x": 1.1},
        {"m_K": 0.75, "E": 1.1, "T_1y": 1.2, "T_1x": 0.9},
    ],
)
def test_the_model_learns_the_lags_and_tracks_as_if_told_them(factors: dict[str, float]) -> None:
    p, plant, (off, on, told) = _runs(factors, seed=3)
    assert off.T_1y_model is not None and off.T_1x_model is not None
    assert on.T_1y_model is not None and on.T_1x_model is not None
    # Off: the nominal lags throughout; on: they start nominal and end at the plant's.
    assert np.all(off.T_1y_model == p.T_1y) and np.all(off.T_1x_model == p.T_1x)
    assert on.T_1y_model[0] == p.T_1y and on.T_1x_model[0] == p.T_1x
    assert on.T_1y_model[-1] == pytest.approx(plant.T_1y, rel=0.01)
    assert on.T_1x_model[-1] == pytest.approx(plant.T_1x, rel=0.01)
    # After the first move the loop tracks as with the exact lags told.
    assert _later(on, "max_abs_e_x") == pytest.approx(_later(told, "max_abs_e_x"), abs=0.02e-3)
    assert _later(on, "max_abs_e_y") == pytest.approx(_later(told, "max_abs_e_y"), abs=0.1e-3)
    # A slow cage drive (T_1x x 1.1) lags the nominal feedforward (16): learning
    # it cuts the later moves' e_x by more than half. A fast one (x 0.9) does
    # not gain: the nominal lag's excess offsets the half sample that the held
    # command lags by (t_s / 2 = 1.5 ms).
    if factors["T_1x"] > 1.0:
        assert _later(on, "max_abs_e_x") < 0.5 * _later(off, "max_abs_e_x")


def test_bad_drive_lag_settings_are_value_errors_naming_the_field() -> None:
    p = rf.Params.lab_rig()
    bad = dataclasses.replace(
        rf.ControllerConfig.robust(),
        drive_lag=rf.DriveLagSettings(enabled=True, forgetting=1.5),
    )
    with pytest.raises(ValueError, match="drive_lag.forgetting"):
        rf.simulate(rf.scenarios.paper(p), params=p, controller=bad)
