"""The design model (eq. 5-15, 42-53) against independent numpy/scipy references."""

import math
import pickle

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

import rackfeeder as rf
from rackfeeder import model

KAPPAS = [0.0, 0.25, 0.5, 0.85, 1.0]
CAGES = ["paper", "energy"]


def mdk_by_hand(p, k, cage="paper"):
    """Eq. (5)-(7) written out again, independently of the Rust code; ``cage``
    "energy" takes the cage term of m22 from the kinetic energy (k**4)."""
    cage_k = k**2 if cage == "paper" else k**4
    rAl = p.rho * p.A * p.l
    m11 = p.m_S + rAl + p.m_K + p.m_E
    m12 = 3 / 8 * rAl + p.m_K * k**2 / 2 * (3 - k) + p.m_E
    m22 = (
        33 / 140 * rAl
        + 6 * p.rho * p.I_zB / (5 * p.l)
        + p.m_K * cage_k / 4 * (3 - k) ** 2
        + 9 * p.theta_K * k**2 / p.l**2 * (1 - k + k**2 / 4)
        + p.m_E
    )
    d22 = 3 * p.k_d * p.E * p.I_zB / p.l**3
    k22 = (
        3 * p.E * p.I_zB / p.l**3
        - 3 / 8 * p.rho * p.A * p.g
        - 3 * p.m_K * p.g * k**3 / p.l * (1 + 3 * k**2 / 20 - 3 * k / 4)
        - 6 * p.m_E * p.g / (5 * p.l)
    )
    M = np.array([[m11, m12], [m12, m22]])
    D = np.array([[0, 0], [0, d22]])
    K = np.array([[0, 0], [0, k22]])
    return M, D, K


def assemble_A(My, Dy, K):
    """Eq. (12)-(13) with numpy's inverse of M_y."""
    Myi = np.linalg.inv(My)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Myi @ K, -Myi @ Dy]])
    b = np.concatenate([np.zeros(2), Myi @ np.array([1.0, 0.0])])
    return A, b


@pytest.mark.parametrize("cage", CAGES)
@pytest.mark.parametrize("kappa", KAPPAS)
def test_mdk_against_formulas(p, kappa, cage):
    got_mdk = model.mass_damping_stiffness(p, kappa, cage_inertia=cage)
    for got, ref in zip(got_mdk, mdk_by_hand(p, kappa, cage), strict=True):
        assert got.shape == (2, 2) and got.dtype == np.float64
        np.testing.assert_allclose(got, ref, rtol=1e-13, atol=0)


@pytest.mark.parametrize("cage", CAGES)
@pytest.mark.parametrize("kappa", KAPPAS)
def test_state_space_against_numpy_inverse_of_My(p, kappa, cage):
    My, Dy = model.velocity_controlled_matrices(p, kappa, cage_inertia=cage)
    M, D, K = mdk_by_hand(p, kappa, cage)
    np.testing.assert_allclose(My, [[p.T_1y, 0], [M[1, 0], M[1, 1]]], rtol=1e-14)
    np.testing.assert_allclose(Dy, [[1, 0], [0, D[1, 1]]], rtol=1e-14)
    A_ref, b_ref = assemble_A(My, Dy, K)
    ss = model.state_space(p, kappa, cage_inertia=cage)
    A, B, C, D = ss
    assert isinstance(ss, model.StateSpace) and ss.A is A and ss.D is D
    assert A.shape == (4, 4) and B.shape == (4, 1) and C.shape == (1, 4) and D.shape == (1, 1)
    np.testing.assert_allclose(A, A_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(B[:, 0], b_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(C, [[1, kappa**2 * (3 - kappa) / 2, 0, 0]], rtol=1e-15)
    np.testing.assert_array_equal(D, [[0.0]])


def test_state_space_is_what_scipy_signal_expects(p):
    """(A, B, C, D) unpacks straight into scipy.signal (2-D B, C, D)."""
    ss = model.state_space(p, 0.5, cage_inertia="energy")
    sys = scipy.signal.StateSpace(*ss)
    assert sys.B.shape == (4, 1) and sys.C.shape == (1, 4) and sys.D.shape == (1, 1)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(tuple(ss), 0.003, method="zoh")
    a, b = model.discretize(ss.A, ss.B[:, 0], 0.003, method="zoh")
    np.testing.assert_allclose(a, Ad, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(b, Bd[:, 0], rtol=1e-11, atol=1e-14)
    np.testing.assert_array_equal(Cd, ss.C)
    np.testing.assert_array_equal(Dd, ss.D)
    # C (sI - A)^-1 B + D on the imaginary axis against the transfer function (44).
    num, den = model.transfer_function(p, 0.5, cage_inertia="energy")
    for w in (0.5, 5.0, 50.0):
        s = 1j * w
        h = (ss.C @ np.linalg.solve(s * np.eye(4) - ss.A, ss.B) + ss.D)[0, 0]
        h_ref = np.polyval(num[::-1], s) / np.polyval(den[::-1], s)
        assert h == pytest.approx(h_ref, rel=1e-9)


@pytest.mark.parametrize("kappa", [0.0, 0.3, 0.5, 0.9, 1.0])
def test_energy_model_equals_the_truth_plant_with_one_ritz_function(p, kappa):
    """The energy-consistent design model is the truth plant's N = 1 assembly
    (Gauss quadrature of the energies), entry by entry, and so is its mode."""
    plant = rf.Plant(p, modes=1, sensors=rf.SensorConfig(noise=False))
    m = plant.matrices(kappa)
    M, D, K = model.mass_damping_stiffness(p, kappa, cage_inertia="energy")
    assert M[0, 0] == pytest.approx(m["M_yy"], rel=1e-12)
    assert M[0, 1] == pytest.approx(m["M_qy"][0], rel=1e-12)
    assert M[1, 1] == pytest.approx(m["M_qq"][0, 0], rel=1e-12)
    assert D[1, 1] == pytest.approx(m["D"][0, 0], rel=1e-12)
    assert K[1, 1] == pytest.approx(m["K"][0, 0], rel=1e-12)
    f, _ = model.first_mode(p, kappa, cage_inertia="energy")
    assert f == pytest.approx(plant.frequencies(kappa)[0], rel=1e-12)


def test_energy_and_paper_m22_at_half_height_by_hand(p):
    # kappa = 0.5: kappa^2 = 1/4, kappa^4 = 1/16, (3 - kappa)^2 = 25/4.
    rest = (
        33 / 140 * p.rho * p.A * p.l
        + 6 * p.rho * p.I_zB / (5 * p.l)
        + 9 * p.theta_K / 4 / p.l**2 * (9 / 16)
        + p.m_E
    )
    for cage, share in (("paper", 1 / 4), ("energy", 1 / 16)):
        M, _, _ = model.mass_damping_stiffness(p, 0.5, cage_inertia=cage)
        assert M[1, 1] == pytest.approx(rest + p.m_K * share * 25 / 16, rel=1e-14)
    # the figures of the docs: 2.98 Hz as printed, 3.54 Hz from the energy
    assert model.first_mode(p, 0.5)[0] == pytest.approx(2.98, abs=0.005)
    assert model.first_mode(p, 0.5, cage_inertia="energy")[0] == pytest.approx(3.54, abs=0.005)


def test_unknown_cage_inertia_is_a_value_error(p):
    fs = (
        model.state_space,
        model.mass_damping_stiffness,
        model.velocity_controlled_matrices,
        model.transfer_function,
        model.feedforward_gains,
        model.first_mode,
    )
    for f in fs:
        with pytest.raises(ValueError, match="cage_inertia.*heavy"):
            f(p, 0.5, cage_inertia="heavy")
    with pytest.raises(ValueError, match="cage_inertia"):
        model.desired_state(p, 0.5, np.zeros(6), cage_inertia="Energy")


@pytest.mark.parametrize(
    ("kappa", "f_vel", "f_force"), [(0.0, 3.83, 4.09), (0.5, 2.98, 3.25), (1.0, 2.33, 2.76)]
)
def test_bending_frequencies(p, kappa, f_vel, f_force):
    # Velocity-controlled model: eigenvalues of an A_y assembled independently.
    M, D, K = mdk_by_hand(p, kappa)
    My = np.array([[p.T_1y, 0], [M[1, 0], M[1, 1]]])
    Dy = np.array([[1, 0], [0, D[1, 1]]])
    A_ref, _ = assemble_A(My, Dy, K)
    A = model.state_space(p, kappa).A
    for mat in (A_ref, A):
        ev = np.linalg.eigvals(mat)
        osc = ev[np.abs(ev.imag) > 1e-6]
        assert len(osc) == 2
        wn = np.abs(osc[0])
        zeta = -osc[0].real / wn
        assert wn / (2 * math.pi) == pytest.approx(f_vel, abs=0.006)
        assert 0.003 <= zeta <= 0.005
    f, zeta = model.first_mode(p, kappa)
    assert f == pytest.approx(wn / (2 * math.pi), rel=1e-9)
    # Force-driven model (4): the M-K pencil with a free carriage.
    Mr, _, Kr = model.mass_damping_stiffness(p, kappa)
    w2 = scipy.linalg.eig(Kr, Mr, right=False)
    w2 = np.sort(np.real(w2[np.isfinite(w2)]))
    assert w2[0] == pytest.approx(0.0, abs=1e-9)  # rigid-body mode of the carriage
    assert math.sqrt(w2[1]) / (2 * math.pi) == pytest.approx(f_force, abs=0.006)


@pytest.mark.parametrize("cage", CAGES)
@pytest.mark.parametrize("kappa", KAPPAS)
def test_transfer_function_against_ss2tf(p, kappa, cage):
    num_ref, den_ref = scipy.signal.ss2tf(*model.state_space(p, kappa, cage_inertia=cage))
    num_ref = num_ref[0] / den_ref[0]
    den_ref = den_ref / den_ref[0]
    num, den = model.transfer_function(p, kappa, cage_inertia=cage)
    assert num.shape == (3,) and den.shape == (5,) and den[4] == 1.0
    # ss2tf gives descending powers; ours are ascending.
    np.testing.assert_allclose(den, den_ref[::-1], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(num, num_ref[::-1][:3], rtol=1e-9, atol=1e-9)
    assert np.allclose(num_ref[::-1][3:], 0, atol=1e-9)


@pytest.mark.parametrize("cage", CAGES)
@pytest.mark.parametrize("kappa", KAPPAS)
def test_feedforward_gains_coefficient_comparison(p, kappa, cage):
    num, den = model.transfer_function(p, kappa, cage_inertia=cage)
    kV = model.feedforward_gains(p, kappa, cage_inertia=cage)
    assert kV.shape == (5,)
    prod = np.polynomial.polynomial.polymul(num, kV)  # ascending powers
    np.testing.assert_allclose(prod[:5], den, rtol=1e-12, atol=1e-12)
    assert kV[0] == 0.0 and kV[1] == pytest.approx(1.0) and kV[2] == pytest.approx(p.T_1y)


@pytest.mark.parametrize("cage", CAGES)
@pytest.mark.parametrize("kappa", [0.05, 0.25, 0.5, 0.85, 1.0])
def test_desired_state_satisfies_49_to_52(p, kappa, cage):
    ss = model.state_space(p, kappa, cage_inertia=cage)
    A, b = ss.A, ss.B[:, 0]
    kV = model.feedforward_gains(p, kappa, cage_inertia=cage)
    rng = np.random.default_rng(7)
    for _ in range(5):
        y = rng.normal(size=6) * np.array([1, 2, 6, 60, 600, 6000])
        x_d, u_d, u_d_dot = model.desired_state(p, kappa, y, cage_inertia=cage)
        assert x_d.shape == (4,)
        assert u_d == pytest.approx(kV @ y[:5], rel=1e-12)
        assert u_d_dot == pytest.approx(kV @ y[1:6], rel=1e-12)
        # (49)-(52) from the state equations x' = A x + b u, y = c x:
        c2 = kappa**2 * (3 - kappa) / 2
        ys, v1, ysd, v1d = x_d
        ysdd, v1dd = (A @ x_d + b * u_d)[2:]
        xdot = A @ x_d + b * u_d
        xddot = A @ xdot + b * u_d_dot
        assert ys + c2 * v1 == pytest.approx(y[0], rel=1e-10, abs=1e-10)  # (49)
        assert ysd + c2 * v1d == pytest.approx(y[1], rel=1e-10, abs=1e-10)  # (50)
        assert ysdd + c2 * v1dd == pytest.approx(y[2], rel=1e-9, abs=1e-9)  # (51)
        assert xddot[2] + c2 * xddot[3] == pytest.approx(y[3], rel=1e-9, abs=1e-8)  # (52)


def test_desired_state_at_rest(p):
    x_d, u_d, u_d_dot = model.desired_state(p, 0.5, [1.2, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(x_d, [1.2, 0, 0, 0])
    assert u_d == 0.0 and u_d_dot == 0.0


def zoh_by_expm(A, b, ts):
    """Zero-order hold from the augmented matrix exponential expm([[A, b], [0, 0]] ts)."""
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = A
    aug[:n, n] = b
    E = scipy.linalg.expm(aug * ts)
    return E[:n, :n], E[:n, n]


@pytest.mark.parametrize("ts", [1e-3, 3e-3, 0.05])
def test_zoh_against_expm(p, ts):
    ss = model.state_space(p, 0.5)
    A, b = ss.A, ss.B[:, 0]
    Ad, bd = model.discretize(A, b, ts, method="zoh")
    Ad_ref, bd_ref = zoh_by_expm(A, b, ts)
    np.testing.assert_allclose(Ad, Ad_ref, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(bd, bd_ref, rtol=1e-11, atol=1e-14)
    Ax, bx = model.vertical_state_space(p)
    Axd, bxd = model.discretize(Ax, bx, ts, method="zoh")
    Axd_ref, bxd_ref = zoh_by_expm(Ax, bx, ts)
    np.testing.assert_allclose(Axd, Axd_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(bxd, bxd_ref, rtol=1e-12, atol=1e-15)


def test_euler_is_eq_42(p):
    ss = model.state_space(p, 0.3)
    A, b = ss.A, ss.B[:, 0]
    Ad, bd = model.discretize(A, b, rf.TS_DEFAULT)
    np.testing.assert_array_equal(Ad, np.eye(4) + rf.TS_DEFAULT * A)
    np.testing.assert_array_equal(bd, rf.TS_DEFAULT * b)
    assert rf.TS_DEFAULT == 0.003
    # array-likes (lists) are accepted
    Ad2, _ = model.discretize(A.tolist(), list(b), rf.TS_DEFAULT)
    np.testing.assert_array_equal(Ad, Ad2)


def test_vertical_state_space(p):
    Ax, bx = model.vertical_state_space(p)
    np.testing.assert_array_equal(Ax, [[0, 1], [0, -1 / p.T_1x]])
    np.testing.assert_array_equal(bx, [0, 1 / p.T_1x])


# ---------------------------------------------------------------- parameters


def test_params_attributes_replace_and_toml(p, tmp_path):
    assert p.m_S == 25.0 and p.I_zB == 6.0e-8 and p.T_1y == 0.020 and p.g == 9.81
    p2 = p.replace(m_K=8.0)
    assert p2.m_K == 8.0 and p.m_K == 6.0
    assert p2 != p and p.replace() == p
    path = tmp_path / "rig.toml"
    p2.to_toml(path)
    assert rf.Params.from_toml(path) == p2
    assert rf.Params.from_toml(str(path)) == p2
    assert pickle.loads(pickle.dumps(p2)) == p2
    assert rf.Params(**p.to_dict()) == p
    assert "m_K=6.0" in repr(p)


@pytest.mark.parametrize("field", ["m_K", "l", "E"])
def test_params_attributes_cannot_be_set(p, field):
    """A Params is immutable: no attribute assignment can bypass validation."""
    before = p.to_dict()
    with pytest.raises(AttributeError):
        setattr(p, field, -1.0)
    with pytest.raises(AttributeError):
        p.new_field = 1.0  # type: ignore[attr-defined]
    assert p.to_dict() == before


def test_invalid_params_cannot_be_read_from_toml(p):
    bad = p.to_toml_str().replace("E = 70000000000.0", "E = 1000000.0")
    assert bad != p.to_toml_str()
    with pytest.raises(rf.ParameterError, match="buckles"):
        rf.Params.from_toml_str(bad)
    with pytest.raises(rf.ParameterError, match="T_1y = 0"):
        rf.Params.from_toml_str(p.to_toml_str().replace("T_1y = 0.02", "T_1y = 0.0"))


@pytest.mark.parametrize(
    ("field", "value", "needle"),
    [
        ("m_K", -1.0, "m_K = -1"),
        ("m_S", 0.0, "m_S = 0"),
        ("k_d", -0.1, "k_d = -0.1"),
        ("T_1y", float("nan"), "T_1y = NaN"),
        ("E", float("inf"), "E = inf"),
        ("m_K", 400.0, "buckles"),
    ],
)
def test_invalid_params_raise_parameter_error(p, field, value, needle):
    with pytest.raises(rf.ParameterError, match=needle) as ei:
        p.replace(**{field: value})
    assert isinstance(ei.value, ValueError)


def test_replace_rejects_unknown_and_non_numeric(p):
    with pytest.raises(rf.ParameterError, match="m_X"):
        p.replace(m_X=1.0)
    with pytest.raises(rf.ParameterError, match="m_K"):
        p.replace(m_K="heavy")


def test_toml_errors(p, tmp_path):
    good = p.to_toml_str()
    bad = tmp_path / "bad.toml"
    bad.write_text(good + "m_X = 1.0\n")
    with pytest.raises(rf.ParameterError, match="m_X"):
        rf.Params.from_toml(bad)
    bad.write_text("\n".join(ln for ln in good.splitlines() if not ln.startswith("g ")))
    with pytest.raises(rf.ParameterError, match="missing field `g`"):
        rf.Params.from_toml(bad)
    bad.write_text("this is = = not toml")
    with pytest.raises(rf.ParameterError):
        rf.Params.from_toml(bad)
    with pytest.raises(rf.ParameterError, match="cannot read"):
        rf.Params.from_toml(tmp_path / "missing.toml")


@pytest.mark.parametrize("kappa", [-0.01, 1.01, float("nan"), float("inf")])
def test_bad_kappa_raises_value_error(p, kappa):
    for f in (
        model.state_space,
        model.mass_damping_stiffness,
        model.transfer_function,
        model.feedforward_gains,
        model.first_mode,
    ):
        with pytest.raises(ValueError, match="kappa"):
            f(p, kappa)
    with pytest.raises(ValueError, match="kappa"):
        model.desired_state(p, kappa, np.zeros(6))


def test_bad_arrays_raise_value_error(p):
    ss = model.state_space(p, 0.5)
    A, b = ss.A, ss.B[:, 0]
    with pytest.raises(ValueError, match=r"b must have shape \(4,\), got \(3,\)"):
        model.discretize(A, b[:3], 0.003)
    with pytest.raises(ValueError, match="square"):
        model.discretize(A[:3], b, 0.003)
    with pytest.raises(ValueError, match="square"):
        model.discretize(b, b, 0.003)
    bad = A.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        model.discretize(bad, b, 0.003)
    with pytest.raises(ValueError, match="ts"):
        model.discretize(A, b, -1.0)
    with pytest.raises(ValueError, match="method"):
        model.discretize(A, b, 0.003, method="tustin")
    with pytest.raises(ValueError, match=r"y_derivs must have shape \(6,\)"):
        model.desired_state(p, 0.5, np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        model.desired_state(p, 0.5, [0, 0, np.inf, 0, 0, 0])


positive = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    field=st.sampled_from(rf.Params.names()),
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(min_value=-1e12, max_value=1e12),
    ),
)
def test_hypothesis_replace_is_valid_or_raises(field, value):
    """Any value either gives a valid parameter set or a ParameterError naming the field."""
    p = rf.Params.lab_rig()
    try:
        q = p.replace(**{field: value})
    except rf.ParameterError as e:
        msg = str(e)
        assert field in msg or "buckles" in msg or "non-finite" in msg
        return
    assert getattr(q, field) == value
    # A valid set gives finite matrices everywhere on [0, 1], with K22 > 0.
    for kappa in (0.0, 0.5, 1.0):
        M, D, K = model.mass_damping_stiffness(q, kappa)
        assert np.all(np.isfinite(M)) and K[1, 1] > 0


@settings(max_examples=100, deadline=None)
@given(m_K=positive, E=st.floats(min_value=1e8, max_value=1e12), l=st.floats(0.2, 5.0))
def test_hypothesis_buckling_rule_is_exact(m_K, E, l):
    p = rf.Params.lab_rig()
    try:
        q = p.replace(m_K=m_K, E=E, l=l)
    except rf.ParameterError as e:
        assert "buckles" in str(e) or "K22" in str(e)
        # The rule: the independent formula gives K22(1) <= 0.
        bad = {**p.to_dict(), "m_K": m_K, "E": E, "l": l}

        class P:
            pass

        obj = P()
        obj.__dict__.update(bad)
        assert mdk_by_hand(obj, 1.0)[2][1, 1] <= 0
        return
    assert mdk_by_hand(q, 1.0)[2][1, 1] > 0
