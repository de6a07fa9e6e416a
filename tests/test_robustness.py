"""The industrial parameter set, its scenarios and the robustness harness."""

from __future__ import annotations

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
