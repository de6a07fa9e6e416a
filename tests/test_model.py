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


def mdk_by_hand(p, k):
    """Eq. (5)-(7) written out again, independently of the Rust code."""
    rAl = p.rho * p.A * p.l
    m11 = p.m_S + rAl + p.m_K + p.m_E
    m12 = 3 / 8 * rAl + p.m_K * k**2 / 2 * (3 - k) + p.m_E
    m22 = (
        33 / 140 * rAl
        + 6 * p.rho * p.I_zB / (5 * p.l)
        + p.m_K * k**2 / 4 * (3 - k) ** 2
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


@pytest.mark.parametrize("kappa", KAPPAS)
def test_mdk_against_formulas(p, kappa):
    for got, ref in zip(model.mass_damping_stiffness(p, kappa), mdk_by_hand(p, kappa), strict=True):
        assert got.shape == (2, 2) and got.dtype == np.float64
        np.testing.assert_allclose(got, ref, rtol=1e-13, atol=0)


@pytest.mark.parametrize("kappa", KAPPAS)
def test_state_space_against_numpy_inverse_of_My(p, kappa):
    My, Dy = model.velocity_controlled_matrices(p, kappa)
    M, D, K = mdk_by_hand(p, kappa)
    np.testing.assert_allclose(My, [[p.T_1y, 0], [M[1, 0], M[1, 1]]], rtol=1e-14)
    np.testing.assert_allclose(Dy, [[1, 0], [0, D[1, 1]]], rtol=1e-14)
    A_ref, b_ref = assemble_A(My, Dy, K)
    A, b, c = model.state_space(p, kappa)
    assert A.shape == (4, 4) and b.shape == (4,) and c.shape == (4,)
    np.testing.assert_allclose(A, A_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c, [1, kappa**2 * (3 - kappa) / 2, 0, 0], rtol=1e-15)


@pytest.mark.parametrize(
    ("kappa", "f_vel", "f_force"), [(0.0, 3.83, 4.09), (0.5, 2.98, 3.25), (1.0, 2.33, 2.76)]
)
def test_bending_frequencies(p, kappa, f_vel, f_force):
    # Velocity-controlled model: eigenvalues of an A_y assembled independently.
    M, D, K = mdk_by_hand(p, kappa)
    My = np.array([[p.T_1y, 0], [M[1, 0], M[1, 1]]])
    Dy = np.array([[1, 0], [0, D[1, 1]]])
    A_ref, _ = assemble_A(My, Dy, K)
    A, _, _ = model.state_space(p, kappa)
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


@pytest.mark.parametrize("kappa", KAPPAS)
def test_transfer_function_against_ss2tf(p, kappa):
    A, b, c = model.state_space(p, kappa)
    num_ref, den_ref = scipy.signal.ss2tf(A, b.reshape(4, 1), c.reshape(1, 4), np.zeros((1, 1)))
    num_ref = num_ref[0] / den_ref[0]
    den_ref = den_ref / den_ref[0]
    num, den = model.transfer_function(p, kappa)
    assert num.shape == (3,) and den.shape == (5,) and den[4] == 1.0
    # ss2tf gives descending powers; ours are ascending.
    np.testing.assert_allclose(den, den_ref[::-1], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(num, num_ref[::-1][:3], rtol=1e-9, atol=1e-9)
    assert np.allclose(num_ref[::-1][3:], 0, atol=1e-9)


@pytest.mark.parametrize("kappa", KAPPAS)
def test_feedforward_gains_coefficient_comparison(p, kappa):
    num, den = model.transfer_function(p, kappa)
    kV = model.feedforward_gains(p, kappa)
    assert kV.shape == (5,)
    prod = np.polynomial.polynomial.polymul(num, kV)  # ascending powers
    np.testing.assert_allclose(prod[:5], den, rtol=1e-12, atol=1e-12)
    assert kV[0] == 0.0 and kV[1] == pytest.approx(1.0) and kV[2] == pytest.approx(p.T_1y)


@pytest.mark.parametrize("kappa", [0.05, 0.25, 0.5, 0.85, 1.0])
def test_desired_state_satisfies_49_to_52(p, kappa):
    A, b, c = model.state_space(p, kappa)
    kV = model.feedforward_gains(p, kappa)
    rng = np.random.default_rng(7)
    for _ in range(5):
        y = rng.normal(size=6) * np.array([1, 2, 6, 60, 600, 6000])
        x_d, u_d, u_d_dot = model.desired_state(p, kappa, y)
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


@pytest.mark.parametrize("ts", [1e-3, 3e-3, 0.05])
def test_zoh_against_expm(p, ts):
    A, b, _ = model.state_space(p, 0.5)
    Ad, bd = model.discretize(A, b, ts, method="zoh")
    aug = np.zeros((5, 5))
    aug[:4, :4] = A
    aug[:4, 4] = b
    E = scipy.linalg.expm(aug * ts)
    np.testing.assert_allclose(Ad, E[:4, :4], rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(bd, E[:4, 4], rtol=1e-11, atol=1e-14)
    Ax, bx = model.vertical_state_space(p)
    Axd, bxd = model.discretize(Ax, bx, ts, method="zoh")
    aug = np.zeros((3, 3))
    aug[:2, :2] = Ax
    aug[:2, 2] = bx
    E = scipy.linalg.expm(aug * ts)
    np.testing.assert_allclose(Axd, E[:2, :2], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(bxd, E[:2, 2], rtol=1e-12, atol=1e-15)


def test_euler_is_eq_42(p):
    A, b, _ = model.state_space(p, 0.3)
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
    A, b, _ = model.state_space(p, 0.5)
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
