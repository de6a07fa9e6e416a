"""TerminalMpc (mpc-core) through the binding, against independent numpy/scipy
references: forward simulation, central finite differences, the Moore-Penrose
pseudo-inverse (numpy pinv, scipy lstsq)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import rackfeeder as rf

TS = 0.01


def plant(kappa: float, ts: float = TS) -> tuple[np.ndarray, np.ndarray]:
    """Euler-discretised carriage with one kappa-dependent elastic mode (n = 4)."""
    t1, zeta = 0.05, 0.02
    w = 2 * np.pi * (3.0 - kappa)
    alpha = 0.5 + 0.5 * kappa
    ac = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [0, 0, -1 / t1, 0],
            [0, -w * w, alpha / t1, -2 * zeta * w],
        ]
    )
    bc = np.array([0, 0, 1 / t1, -alpha / t1])
    return np.eye(4) + ts * ac, ts * bc


def schedule(m: int, ts: float = TS) -> tuple[np.ndarray, np.ndarray]:
    """(M, 4, 4) and (M, 4): kappa rising along the horizon."""
    pairs = [plant(i / max(m - 1, 1), ts) for i in range(m)]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def simulate(a: np.ndarray, b: np.ndarray, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
    m = len(u)
    a3 = np.broadcast_to(a, (m, *a.shape[-2:])) if a.ndim == 2 else a
    b2 = np.broadcast_to(b, (m, b.shape[-1])) if b.ndim == 1 else b
    x = np.array(x0, dtype=float)
    for i in range(m):
        x = a3[i] @ x + b2[i] * u[i]
    return x


def jacobian_np(a: np.ndarray, b: np.ndarray, m: int) -> np.ndarray:
    """J[:, i] = A_{M-1} ... A_{i+1} b_i, by explicit products (independent of the core)."""
    a3 = np.broadcast_to(a, (m, 4, 4)) if a.ndim == 2 else a
    b2 = np.broadcast_to(b, (m, 4)) if b.ndim == 1 else b
    cols = []
    for i in range(m):
        c = b2[i].copy()
        for k in range(i + 1, m):
            c = a3[k] @ c
        cols.append(c)
    return np.array(cols).T


X0 = np.array([0.0, 0.01, 0.1, -0.2])
XD = np.array([0.3, 0.0, 0.0, 0.0])


def test_exports() -> None:
    assert "TerminalMpc" in rf.__all__ and "MpcInfo" in rf.__all__
    mpc = rf.TerminalMpc(n=4, horizon=10)
    assert (mpc.n, mpc.horizon, mpc.mu, mpc.eta, mpc.armijo, mpc.iterations) == (
        4,
        10,
        1e-9,
        1.0,
        False,
        1,
    )
    assert mpc.u_min is None and mpc.u_max is None and mpc.penalty_weight == 1.0
    assert "TerminalMpc(n=4, horizon=10" in repr(mpc)


@pytest.mark.parametrize("m", [10, 25, 50, 100])
def test_lti_one_step_zeroes_the_terminal_error(m: int) -> None:
    ts = 0.3 / m
    a, b = plant(0.5, ts)
    mpc = rf.TerminalMpc(n=4, horizon=m, mu=0.0, eta=1.0)
    u0 = 0.05 * np.sin(np.arange(m))
    v, info = mpc.step(X0, a, b, u0, XD)
    assert v.shape == (m,) and v.dtype == np.float64
    e0 = np.linalg.norm(simulate(a, b, X0, u0) - XD)
    e1 = np.linalg.norm(simulate(a, b, X0, v) - XD)
    assert e1 <= 1e-9 * e0
    assert info.cost_before == pytest.approx(0.5 * e0**2, rel=1e-12)
    assert info.cost_after <= 1e-18 * info.cost_before
    assert (info.eta, info.trials, info.iterations) == (1.0, 0, 1)
    assert "MpcInfo(cost_before=" in repr(info)


@pytest.mark.parametrize("lpv", [False, True])
def test_jacobian_against_central_differences(lpv: bool) -> None:
    m = 30
    a, b = schedule(m) if lpv else plant(0.5)
    mpc = rf.TerminalMpc(n=4, horizon=m)
    u = np.sin(0.3 * np.arange(m))
    mpc.step(X0, a, b, u, XD)
    jac = mpc.jacobian()
    assert jac.shape == (4, m)
    h = 1e-4
    fd = np.empty((4, m))
    for i in range(m):
        up, um = u.copy(), u.copy()
        up[i] += h
        um[i] -= h
        fd[:, i] = (simulate(a, b, X0, up) - simulate(a, b, X0, um)) / (2 * h)
    assert np.max(np.abs(jac - fd)) <= 1e-9 * np.max(np.abs(fd))
    # and against the explicit product formula (38), (39)
    ref = jacobian_np(a, b, m)
    assert np.max(np.abs(jac - ref)) <= 1e-13 * np.max(np.abs(ref))


@pytest.mark.parametrize("lpv", [False, True])
def test_delta_u_is_the_minimum_norm_solution(lpv: bool) -> None:
    m = 30
    a, b = schedule(m) if lpv else plant(0.4)
    u = np.full(m, 0.02)
    mpc = rf.TerminalMpc(n=4, horizon=m, mu=0.0)
    v, _ = mpc.step(X0, a, b, u, XD)
    e = simulate(a, b, X0, u) - XD
    jac = jacobian_np(a, b, m)
    du_pinv = -np.linalg.pinv(jac) @ e
    du_lstsq = -scipy.linalg.lstsq(jac, e)[0]  # gelsd: the minimum-norm solution
    du = v - u
    scale = np.max(np.abs(du_pinv))
    assert np.max(np.abs(du - du_pinv)) <= 1e-9 * scale
    assert np.max(np.abs(du - du_lstsq)) <= 1e-9 * scale


def test_mu_is_tikhonov() -> None:
    m, mu = 20, 1e-3
    a, b = plant(0.5)
    u = np.zeros(m)
    v, _ = rf.TerminalMpc(n=4, horizon=m, mu=mu).step(X0, a, b, u, XD)
    jac = jacobian_np(a, b, m)
    e = simulate(a, b, X0, u) - XD
    ref = -np.linalg.solve(jac.T @ jac + mu * np.eye(m), jac.T @ e)
    np.testing.assert_allclose(v - u, ref, rtol=1e-9, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("m", [5, 25, 100])
def test_lpv_horizons(m: int) -> None:
    a, b = schedule(m, ts=0.3 / m)
    assert not np.allclose(a[0], a[-1])
    mpc = rf.TerminalMpc(n=4, horizon=m, mu=0.0)
    u = np.zeros(m)
    v, info = mpc.step(X0, a, b, u, XD)
    e0 = np.linalg.norm(simulate(a, b, X0, u) - XD)
    e1 = np.linalg.norm(simulate(a, b, X0, v) - XD)
    assert e1 <= 1e-9 * e0
    # frozen kappa (LTI) gives a different step
    v_lti, _ = mpc.step(X0, a[0], b[0], u, XD)
    assert np.max(np.abs(v_lti - v)) > 1e-3 * np.max(np.abs(v))
    # mixed: per-stage A with a common b
    v_mix, _ = mpc.step(X0, a, b[0], u, XD)
    assert np.linalg.norm(simulate(a, b[0], X0, v_mix) - XD) <= 1e-9 * e0


def test_armijo_trials_within_bound() -> None:
    m = 50
    a, b = schedule(m)
    mpc = rf.TerminalMpc(n=4, horizon=m, armijo=True, armijo_max_trials=5, iterations=2)
    _, info = mpc.step(X0, a, b, np.zeros(m), XD)
    assert info.cost_after < info.cost_before
    assert 1 <= info.trials <= 2 * 5
    assert not info.line_search_failed


def test_penalty_pulls_the_step_back_inside_the_bounds() -> None:
    """Stated tolerance (as in the Rust tests and docs): violation <= 1e-5 (u_max - u_min)
    after 30 iterations, terminal error <= 1e-8."""
    m = 50
    a, b = plant(0.5)
    xd = np.array([0.5, 0.0, 0.0, 0.0])
    free, _ = rf.TerminalMpc(n=4, horizon=m).step(np.zeros(4), a, b, np.zeros(m), xd)
    bound = 0.95 * np.max(np.abs(free))
    assert np.max(np.abs(free)) - bound > 0.04 * np.max(np.abs(free))
    mpc = rf.TerminalMpc(
        n=4, horizon=m, iterations=30, u_min=-bound, u_max=bound, penalty_weight=10.0
    )
    v, info = mpc.step(np.zeros(4), a, b, np.zeros(m), xd)
    violation = max(0.0, np.max(np.abs(v)) - bound)
    assert violation <= 1e-5 * 2 * bound
    assert np.linalg.norm(simulate(a, b, np.zeros(4), v) - xd) <= 1e-8
    assert info.penalty_active and info.penalty < 1e-6
    assert (mpc.u_min, mpc.u_max) == (-bound, bound)


def test_shift_warm_start_closed_loop() -> None:
    m = 50
    a, b = plant(0.5)
    mpc = rf.TerminalMpc(n=4, horizon=m)
    x, u = np.zeros(4), np.zeros(m)
    xd = np.array([0.2, 0.0, 0.0, 0.0])
    for _ in range(300):
        v, _ = mpc.step(x, a, b, u, xd)
        x = a @ x + b * v[0]
        u = rf.TerminalMpc.shift(v, 0.0)
    assert np.linalg.norm(x - xd) < 1e-6
    np.testing.assert_array_equal(rf.TerminalMpc.shift([1.0, 2.0, 3.0], 9.0), [2.0, 3.0, 9.0])


def test_deterministic_bit_identical() -> None:
    m = 60
    a, b = schedule(m)
    cfg = dict(n=4, horizon=m, armijo=True, iterations=3, u_min=-0.3, u_max=0.3)
    u = 0.2 * np.sin(np.arange(m))
    v1, i1 = rf.TerminalMpc(**cfg).step(X0, a, b, u, XD)
    mpc = rf.TerminalMpc(**cfg)
    mpc.step(-X0, a, b, -u, XD)  # dirty the workspace
    v2, i2 = mpc.step(X0, a, b, u, XD)
    assert v1.tobytes() == v2.tobytes()
    assert repr(i1) == repr(i2)


def test_inputs_are_converted() -> None:
    """Lists, integer arrays and non-contiguous views are accepted."""
    m = 8
    a, b = plant(0.5)
    mpc = rf.TerminalMpc(n=4, horizon=m)
    ref, _ = mpc.step(X0, a, b, np.zeros(m), XD)
    v, _ = mpc.step(list(X0), np.asfortranarray(a), b.tolist(), [0] * m, XD[::1])
    assert v.tobytes() == ref.tobytes()
    big = np.zeros((4, 8))
    big[:, ::2] = a
    v, _ = mpc.step(X0, big[:, ::2], b, np.zeros(2 * m)[::2], XD)
    assert v.tobytes() == ref.tobytes()


@pytest.mark.parametrize("n", [2, 6, 8])
def test_other_sizes(n: int) -> None:
    m = 20
    rng = np.random.default_rng(n)
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    a = 0.98 * q  # a damped rotation: A^k b spans R^n well within M = 20
    b = rng.standard_normal(n)
    x0, xd = rng.standard_normal(n), rng.standard_normal(n)
    v, _ = rf.TerminalMpc(n=n, horizon=m, mu=0.0).step(x0, a, b, np.zeros(m), xd)
    e0 = np.linalg.norm(simulate(a, b, x0, np.zeros(m)) - xd)
    assert np.linalg.norm(simulate(a, b, x0, v) - xd) <= 1e-8 * e0


# ---- errors ----


def test_unsupported_n() -> None:
    with pytest.raises(ValueError, match=r"n = 5 is not supported.*\{2, 4, 6, 8\}"):
        rf.TerminalMpc(n=5, horizon=10)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(mu=-1.0), "mu"),
        (dict(eta=0.0), "eta"),
        (dict(eta=1.5), "eta"),
        (dict(iterations=0), "iterations"),
        (dict(armijo=True, armijo_max_trials=0), "armijo.max_trials"),
        (dict(armijo=True, armijo_c1=1.0), "armijo.c1"),
        (dict(armijo=True, armijo_rho=0.0), "armijo.rho"),
        (dict(u_min=float("nan")), "u_min"),
        (dict(u_max=float("inf")), "u_max"),
        (dict(penalty_weight=0.0), "penalty_weight"),
        (dict(horizon=0), "horizon"),
        (dict(u_min=1.0, u_max=-1.0), "u_min = 1 must be < u_max = -1"),
    ],
)
def test_config_validation(kwargs: dict, field: str) -> None:
    args = dict(n=4, horizon=10) | kwargs
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        rf.TerminalMpc(**args)


def test_bad_shapes_name_the_argument_and_shape() -> None:
    m = 10
    a, b = plant(0.5)
    mpc = rf.TerminalMpc(n=4, horizon=m)
    u = np.zeros(m)
    cases = [
        ((X0[:3], a, b, u, XD), r"x0 must have shape \(4,\), got \(3,\)"),
        ((X0, a[:3], b, u, XD), r"A must have shape \(4, 4\) or \(10, 4, 4\), got \(3, 4\)"),
        ((X0, a, np.zeros((9, 4)), u, XD), r"b must have shape \(4,\) or \(10, 4\), got \(9, 4\)"),
        ((X0, a, b, np.zeros(9), XD), r"u_init must have shape \(10,\), got \(9,\)"),
        ((X0, a, b, u, np.zeros((4, 1))), r"x_d must have shape \(4,\), got \(4, 1\)"),
    ]
    for args, msg in cases:
        with pytest.raises(ValueError, match=msg):
            mpc.step(*args)


def test_non_finite_inputs() -> None:
    m = 10
    a, b = plant(0.5)
    mpc = rf.TerminalMpc(n=4, horizon=m)
    bad_a = a.copy()
    bad_a[1, 2] = np.nan
    u = np.zeros(m)
    u[3] = np.inf
    for args, name in [
        ((X0, bad_a, b, np.zeros(m), XD), "A"),
        ((X0, a, b, u, XD), "u_init"),
        ((np.full(4, np.nan), a, b, np.zeros(m), XD), "x0"),
        ((X0, a, b * np.nan, np.zeros(m), XD), "b"),
    ]:
        with pytest.raises(ValueError, match=f"{name} must be finite"):
            mpc.step(*args)


def test_singular_s_raises_solver_error() -> None:
    m = 10
    mpc = rf.TerminalMpc(n=4, horizon=m, mu=0.0)
    with pytest.raises(rf.SolverError, match="not positive definite") as exc:
        mpc.step(np.zeros(4), np.eye(4), np.array([1.0, 0, 0, 0]), np.zeros(m), np.ones(4))
    assert isinstance(exc.value, RuntimeError)
    # mu > 0 regularises the same problem
    v, _ = rf.TerminalMpc(n=4, horizon=m).step(
        np.zeros(4), np.eye(4), np.array([1.0, 0, 0, 0]), np.zeros(m), np.ones(4)
    )
    assert np.all(np.isfinite(v))


# ---- property test: the minimum-norm step (30) for random systems ----


def jacobian_lpv(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """J = dphi_M/du of a stage-wise model by the chain rule, (n, M)."""
    m, n = b.shape
    jac = np.empty((n, m))
    for i in range(m):
        c = b[i]
        for k in range(i + 1, m):
            c = a[k] @ c
        jac[:, i] = c
    return jac


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(4, 40),
    n=st.sampled_from([2, 4]),
)
def test_min_norm_step_property(seed: int, m: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    a = np.eye(n) + 0.1 * rng.standard_normal((m, n, n))
    b = rng.standard_normal((m, n))
    x0, xd, u = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(m)
    jac = jacobian_lpv(a, b)
    assume(np.linalg.cond(jac) < 1e6 and np.max(np.abs(jac)) < 1e6)
    v, _ = rf.TerminalMpc(n=n, horizon=m, mu=0.0).step(x0, a, b, u, xd)
    e = simulate(a, b, x0, u) - xd
    ref = -np.linalg.pinv(jac) @ e
    assert np.max(np.abs((v - u) - ref)) <= 1e-7 * max(np.max(np.abs(ref)), 1e-300)


# ---- hard bounds (bounds="active_set") against scipy's bounded least squares ----


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.sampled_from([10, 25, 40]),
    frac=st.sampled_from([0.9, 0.5, 0.2]),
    lpv=st.booleans(),
)
def test_active_set_step_is_the_box_qp_optimum(seed: int, m: int, frac: float, lpv: bool) -> None:
    """One step with hard bounds = scipy.optimize.lsq_linear (BVLS, an exact
    active-set solver) on min 1/2 |e + J du|^2 + mu/2 |du|^2 over the box."""
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(seed)
    a, b = schedule(m) if lpv else plant(0.5)
    a3 = a if lpv else np.broadcast_to(a, (m, 4, 4))
    b2 = b if lpv else np.broadcast_to(b, (m, 4))
    x0 = np.array([0.0, 0.01, 0.1, 0.0]) * rng.standard_normal(4)
    xd = np.array([0.5 + rng.random(), 0.0, 0.0, 0.0])
    u = 0.3 * rng.standard_normal(m)
    free, _ = rf.TerminalMpc(n=4, horizon=m).step(x0, a, b, u, xd)
    hi = frac * np.max(np.abs(free))
    mu = 1e-6
    mpc = rf.TerminalMpc(
        n=4, horizon=m, mu=mu, u_min=-hi, u_max=hi, bounds="active_set", active_set_passes=400
    )
    v, info = mpc.step(x0, a, b, u, xd)
    assert info.bounds_converged
    assert np.all(v <= hi) and np.all(v >= -hi)
    u_box = np.clip(u, -hi, hi)  # the step starts from u_init projected onto the box
    jac = jacobian_lpv(a3, b2)
    e = simulate(a, b, x0, u_box) - xd
    big = np.vstack([jac, np.sqrt(mu) * np.eye(m)])
    rhs = np.concatenate([-e, np.zeros(m)])
    ref = lsq_linear(big, rhs, bounds=(-hi - u_box, hi - u_box), method="bvls", tol=1e-15).x
    scale = hi
    assert np.max(np.abs((v - u_box) - ref)) <= 1e-7 * scale, (
        info,
        np.max(np.abs(v - u_box - ref)),
    )


def test_bounds_option_is_checked_and_reported() -> None:
    with pytest.raises(ValueError, match='bounds = "hard" is not one of'):
        rf.TerminalMpc(n=4, horizon=10, bounds="hard")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="mu"):
        rf.TerminalMpc(n=4, horizon=10, mu=0.0, u_max=1.0, bounds="active_set")
    mpc = rf.TerminalMpc(n=4, horizon=10, u_max=1.0, bounds="active_set")
    assert mpc.bounds == "active_set" and mpc.active_set_passes == 64
    assert 'bounds="active_set"' in repr(mpc)
    assert rf.TerminalMpc(n=4, horizon=10).bounds == "penalty"


def _bounds_benchmark():  # type: ignore[no-untyped-def]
    """benches/bounds_regulation.py as a module (benches/ is not a package)."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benches" / "bounds_regulation.py"
    spec = importlib.util.spec_from_file_location("bounds_regulation", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_hard_bounds_regulation_solves_each_step_and_settles() -> None:
    """The peer benchmark's loop (benches/bounds_regulation.py): along a regulation in
    which the bounds bind, every active-set step attains the optimum of its box problem
    (scipy's BVLS on the same J, e, mu; compared by objective, the problem being
    ill-conditioned at mu = 1e-9), and the weighted active-set step settles from an
    offset out of reach of one horizon without leaving the box."""
    from scipy.optimize import lsq_linear

    br = _bounds_benchmark()
    p = rf.Params.lab_rig()
    a, b = br.discrete_model(p, br.KAPPA, br.TS, "euler")
    b = np.asarray(b, dtype=float).reshape(-1)
    c = np.asarray(rf.model.state_space(p, br.KAPPA)[2], dtype=float).reshape(-1)
    m, mu = br.M, br.MU
    jac = jacobian_lpv(np.broadcast_to(a, (m, 4, 4)), np.broadcast_to(b, (m, 4)))
    a_m = np.linalg.matrix_power(a, m)
    big = np.vstack([jac, np.sqrt(mu) * np.eye(m)])
    ours = br.Ours(a, b, bounds="active_set")
    x = np.array([0.07, 0.0, 0.0, 0.0])
    held = 0
    for _ in range(120):
        u0 = ours.u.copy()
        v, info = ours.mpc.step(x, a, b, u0, np.zeros(4))
        ours.u = rf.TerminalMpc.shift(v, 0.0)
        e = a_m @ x + jac @ u0
        ref = lsq_linear(
            big,
            np.concatenate([-e, np.zeros(m)]),
            bounds=(-br.U_MAX - u0, br.U_MAX - u0),
            method="bvls",
            tol=1e-15,
        ).x

        def objective(du: np.ndarray, e: np.ndarray = e) -> float:
            return float(0.5 * np.sum((e + jac @ du) ** 2) + 0.5 * mu * du @ du)

        assert info.bounds_converged
        assert np.all(np.abs(v) <= br.U_MAX)
        # relative to the cost at du = 0, with a floor at rounding level (|e| ~ 1e-10 m)
        assert objective(v - u0) <= objective(ref) + 1e-9 * objective(np.zeros(m)) + 1e-20
        held += info.active_bounds > 0
        x = a @ x + b * v[0]
    assert held >= 5, held
    row = br.run("w", br.OursWeighted(a, b, bounds="active_set"), a, b, c, np.array([-0.8]), 700)
    assert row.settled == 1 and row.peak_command <= br.U_MAX
