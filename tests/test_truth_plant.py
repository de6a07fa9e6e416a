"""The truth plant and the rig's sensors through the binding (rf.Plant),
against independent references: the closed form (5)-(7), scipy eigenvalues of
the assembled matrices, the classical cantilever, and sample statistics."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

import rackfeeder as rf

KAPPAS = [0.0, 0.2, 0.5, 0.8, 1.0]


def quiet(p: rf.Params, modes: int = 3, delay_steps: int = 1, **kw: object) -> rf.Plant:
    """A plant with ideal sensors (no noise, no quantisation)."""
    sensors = rf.SensorConfig.ideal(delay_steps=delay_steps)
    return rf.Plant(p, sensors=sensors, modes=modes, **kw)  # type: ignore[arg-type]


def closed_form(p: rf.Params, kappa: float) -> dict[str, float]:
    """Eq. (5)-(7) written out here. m22's cage term is m_K phi_1(x_K)^2 =
    m_K kappa^4 (3 - kappa)^2 / 4 as it follows from T (eq. 5 as printed has
    kappa^2; both agree at kappa = 0 and 1, see docs/truth-plant.md)."""
    k = kappa
    rAl = p.rho * p.A * p.l
    return {
        "M11": p.m_S + rAl + p.m_K + p.m_E,
        "M12": 3 / 8 * rAl + p.m_K * k**2 / 2 * (3 - k) + p.m_E,
        "m22": 33 / 140 * rAl
        + 6 * p.rho * p.I_zB / (5 * p.l)
        + p.m_K * k**4 / 4 * (3 - k) ** 2
        + 9 * p.theta_K * k**2 / p.l**2 * (1 - k + k**2 / 4)
        + p.m_E,
        "D22": 3 * p.k_d * p.E * p.I_zB / p.l**3,
        "K22": 3 * p.E * p.I_zB / p.l**3
        - 3 / 8 * p.rho * p.A * p.g
        - 3 * p.m_K * p.g * k**3 / p.l * (1 + 3 * k**2 / 20 - 3 * k / 4)
        - 6 * p.m_E * p.g / (5 * p.l),
    }


@pytest.mark.parametrize("kappa", KAPPAS)
def test_n1_matrices_reproduce_eq_5_to_7(p: rf.Params, kappa: float) -> None:
    m = quiet(p, modes=1).matrices(kappa)
    c = closed_form(p, kappa)
    assert m["M_yy"] == pytest.approx(c["M11"], rel=1e-12)
    assert m["M_qy"][0] == pytest.approx(c["M12"], rel=1e-12)
    assert m["M_qq"][0, 0] == pytest.approx(c["m22"], rel=1e-12)
    assert m["D"][0, 0] == pytest.approx(c["D22"], rel=1e-12)
    assert m["K"][0, 0] == pytest.approx(c["K22"], rel=1e-12)
    # The design model's binding agrees on every entry but m22 (equal at the ends).
    M, D, K = rf.model.mass_damping_stiffness(p, kappa)
    assert M[0, 1] == pytest.approx(c["M12"], rel=1e-12)
    assert K[1, 1] == pytest.approx(c["K22"], rel=1e-12)
    assert D[1, 1] == pytest.approx(c["D22"], rel=1e-12)
    if kappa in (0.0, 1.0):
        assert M[1, 1] == pytest.approx(c["m22"], rel=1e-12)


@pytest.mark.parametrize("modes", [1, 2, 3, 6])
@pytest.mark.parametrize("kappa", KAPPAS)
def test_frequencies_match_scipy_eig_of_the_assembled_matrices(
    p: rf.Params, modes: int, kappa: float
) -> None:
    plant = quiet(p, modes=modes)
    m = plant.matrices(kappa)
    w2 = scipy.linalg.eigh(m["K"], m["M_qq"], eigvals_only=True)
    f = np.sqrt(np.sort(w2)) / (2 * np.pi)
    np.testing.assert_allclose(plant.frequencies(kappa), f, rtol=1e-9)
    # Free carriage: the (N+1) pencil with y_S, general eig.
    n = modes
    Mf = np.zeros((n + 1, n + 1))
    Kf = np.zeros((n + 1, n + 1))
    Mf[0, 0] = m["M_yy"]
    Mf[0, 1:] = Mf[1:, 0] = m["M_qy"]
    Mf[1:, 1:] = m["M_qq"]
    Kf[1:, 1:] = m["K"]
    lam = scipy.linalg.eig(Kf, Mf, right=False)
    ff = np.sort(np.sqrt(np.abs(lam.real)))[1:] / (2 * np.pi)
    np.testing.assert_allclose(plant.frequencies_free(kappa), ff, rtol=1e-8)
    assert np.allclose(m["M_qq"], m["M_qq"].T) and np.allclose(m["K"], m["K"].T)
    np.testing.assert_allclose(m["D"], p.k_d * m["K_elastic"], rtol=1e-12)


@pytest.mark.parametrize("modes", [3, 4, 5, 6])
def test_bare_cantilever_limit(p: rf.Params, modes: int) -> None:
    # Params needs m_K > 0 and g > 0: make them negligible.
    q = p.replace(m_K=1e-12, theta_K=0.0, m_E=0.0, g=1e-12)
    f = quiet(q, modes=modes, x_K=0.3).frequencies(0.3)
    c = math.sqrt(q.E * q.I_zB / (q.rho * q.A)) / (2 * math.pi * q.l**2)
    ref = [b**2 * c for b in (1.8751041, 4.6940911, 7.8547574)]
    assert f[0] == pytest.approx(ref[0], rel=5e-3)
    assert f[1] == pytest.approx(ref[1], rel=2e-2)
    if modes >= 4:
        assert f[2] == pytest.approx(ref[2], rel=3e-2 if modes < 6 else 5e-3)


@pytest.mark.parametrize("kappa", KAPPAS)
def test_first_two_frequencies_converge_with_n(p: rf.Params, kappa: float) -> None:
    for name in ("frequencies", "frequencies_free"):
        f5 = getattr(quiet(p, modes=5), name)(kappa)
        f6 = getattr(quiet(p, modes=6), name)(kappa)
        assert abs(f6[0] / f5[0] - 1) < 1e-3
        assert abs(f6[1] / f5[1] - 1) < 1e-2


def test_noise_statistics(p: rf.Params) -> None:
    n = 6000
    sensors = dataclasses.replace(
        rf.SensorConfig(), delay_steps=0, seed=3, carriage=rf.ChannelNoise(sigma=5e-6, quantum=0.0)
    )
    plant = rf.Plant(p, modes=2, sensors=sensors, x_K=0.9)
    plant.set_tip_deflection(0.005)
    ey, eg, ex = [], [], []
    for _ in range(n):
        meas = plant.step(0.2, 0.0)
        s = plant.state
        ey.append(meas.y_S - s["y_S"])
        ex.append(meas.x_K - s["x_K"])
        eg.append(meas.v_1_gauge - s["v_1_gauge"])
        assert meas.t == pytest.approx(s["t"])
    assert np.std(ey) == pytest.approx(5e-6, rel=0.1)
    assert np.std(eg) == pytest.approx(20e-6, rel=0.1)
    # The cage channel keeps its 10 µm quantum: variance sigma^2 + q^2/12.
    assert np.std(ex) == pytest.approx(math.sqrt(5e-6**2 + 10e-6**2 / 12), rel=0.1)
    assert abs(np.mean(eg)) < 4 * 20e-6 / math.sqrt(n)


def test_quantisation_of_positions(p: rf.Params) -> None:
    plant = rf.Plant(p, sensors=rf.SensorConfig(noise=False, delay_steps=0))
    for _ in range(50):
        m = plant.step(0.3, 0.1)
        for v in (m.y_S, m.x_K):
            assert abs(v / 10e-6 - round(v / 10e-6)) < 1e-6
        assert abs(m.y_S - plant.state["y_S"]) <= 5e-6 + 1e-12


def test_deterministic_for_a_seed(p: rf.Params) -> None:
    def run(seed: int) -> list[tuple[float, float, float]]:
        plant = rf.Plant(p, sensors=rf.SensorConfig(seed=seed))
        return [(m.y_S, m.x_K, m.v_1_gauge) for m in (plant.step(0.5, 0.1) for _ in range(100))]

    assert run(11) == run(11)
    assert run(11) != run(12)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_delay_is_exactly_delay_steps(p: rf.Params, delay: int) -> None:
    plant = quiet(p, delay_steps=delay)
    assert plant.delay_steps == delay
    truth = [plant.state["y_S"]]
    for k in range(1, 40):
        m = plant.step(1.0, 0.0)
        truth.append(plant.state["y_S"])
        src = max(k - delay, 0)
        assert m.y_S == truth[src]
        assert m.t == pytest.approx(src * plant.ts)
    # A jump of the true state shows up exactly `delay` samples later.
    y0 = plant.measurement.y_S
    plant.set_state(y_S=plant.state["y_S"] + 0.1)
    seen = [plant.step(0.0, 0.0).y_S - y0 > 0.09 for _ in range(delay + 2)]
    assert seen.index(True) == delay


def test_state_and_fig8_disturbance(p: rf.Params) -> None:
    plant = quiet(p, modes=3, x_K=0.45)
    s = plant.state
    assert set(s) >= {"y_S", "y_S_dot", "x_K", "x_K_dot", "v_1", "v_1_dot", "y_K", "q", "q_dot"}
    assert s["q"].shape == (3,)
    plant.set_tip_deflection(0.01)
    s = plant.state
    assert s["tip"] == pytest.approx(0.01, rel=1e-12)
    assert s["v_1"] == s["q"][0]
    a = plant.ritz(0, [0.45])[0]
    assert s["y_K"] == pytest.approx(s["y_S"] + a @ s["q"], abs=1e-15)
    plant.set_tip_deflection(0.01, shape="first_ritz_only")
    np.testing.assert_array_equal(plant.state["q"], [0.01, 0.0, 0.0])
    # Undamped by control, the beam rings: still well above 5 % after 1 s.
    for _ in range(int(1.0 / plant.ts)):
        plant.step(0.0, 0.0)
    q1 = [plant.step(0.0, 0.0).v_1 for _ in range(200)]
    assert max(abs(v) for v in q1) > 0.5e-3


def test_n1_cage_still_matches_the_design_model(p: rf.Params) -> None:
    # At kappa = 1 eq. (5) as printed and the energy agree: the truth plant
    # with the cage still is the design model (13), discretised exactly here.
    plant = quiet(p, modes=1, x_K=p.l, substeps=50)
    A, B, C, _ = rf.model.state_space(p, 1.0)
    b, c = B[:, 0], C[0]
    # Zero-order hold via the augmented matrix exponential.
    aug = np.zeros((5, 5))
    aug[:4, :4] = A * plant.ts
    aug[:4, 4] = b * plant.ts
    E = scipy.linalg.expm(aug)
    Ad, bd = E[:4, :4], E[:4, 4]
    x = np.zeros(4)
    for k in range(300):
        v = 1.5 * math.sin(k * 0.02)
        plant.step(v, 0.0)
        x = Ad @ x + bd * v
        s = plant.state
        got = np.array([s["y_S"], s["v_1"], s["y_S_dot"], s["v_1_dot"]])
        np.testing.assert_allclose(got, x, atol=1e-9)
        assert s["y_K"] == pytest.approx(c @ x, abs=1e-9)


def test_second_order_drive(p: rf.Params) -> None:
    plant = quiet(p, modes=1, drive="second_order", drive_omega=2 * math.pi * 15, drive_zeta=0.4)
    peak = 0.0
    for _ in range(300):
        plant.step(1.0, 0.0)
        peak = max(peak, plant.state["y_S_dot"])
    assert 1.2 < peak < 1.3
    assert plant.state["y_S_dot"] == pytest.approx(1.0, abs=1e-3)


def test_errors_are_value_errors_with_clear_text(p: rf.Params) -> None:
    with pytest.raises(ValueError, match="modes"):
        rf.Plant(p, modes=0)
    with pytest.raises(ValueError, match="modes"):
        rf.Plant(p, modes=7)
    with pytest.raises(ValueError, match="drive"):
        rf.Plant(p, drive="third_order")
    with pytest.raises(ValueError, match="drive_omega"):
        rf.Plant(p, drive="second_order")
    with pytest.raises(ValueError, match="x_K"):
        rf.Plant(p, x_K=5.0)
    with pytest.raises(ValueError, match="ts"):
        rf.Plant(p, ts=-1.0)
    with pytest.raises(ValueError, match="gauge sigma"):
        rf.Plant(p, sensors=rf.SensorConfig(gauge=rf.ChannelNoise(sigma=-1.0, quantum=0.0)))
    with pytest.raises(rf.ParameterError):
        rf.Plant(p.replace(E=-1.0))
    with pytest.raises(TypeError):
        rf.Plant({"m_S": 1.0})  # type: ignore[arg-type]
    plant = rf.Plant(p, x_K=1.79)
    with pytest.raises(ValueError, match="v_S"):
        plant.step(float("nan"), 0.0)
    before = plant.state
    with pytest.raises(ValueError, match="x_K"):
        for _ in range(100):
            plant.step(0.0, 2.0)
    with pytest.raises(ValueError, match="length"):
        plant.set_state(q=[0.0])
    with pytest.raises(ValueError, match="kappa"):
        plant.frequencies(1.5)
    with pytest.raises(ValueError, match="shape"):
        plant.set_tip_deflection(0.01, shape="bent")
    assert plant.state["t"] >= before["t"]


def test_default_plant_and_repr() -> None:
    plant = rf.Plant()
    assert plant.modes == 3 and plant.ts == rf.TS_DEFAULT and plant.delay_steps == 1
    assert plant.params == rf.Params.lab_rig()
    assert plant.substeps >= 10
    assert "Plant(modes=3" in repr(plant)
    m = plant.step(0.0, 0.0)
    assert set(m.to_dict()) == {"y_S", "x_K", "v_1", "v_1_gauge", "t"}
    assert "Measurement(" in repr(m)
