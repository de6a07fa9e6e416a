"""Peer benchmark of bound treatments: regulation from an offset with binding bounds.

The rack feeder's horizontal design model (13) at kappa = 0.5 (lab rig, Euler (42),
t_s = 3 ms), |v_S| <= 2.5 m/s, horizon M = 25, regulation to x = 0 from ten offsets
of the carriage (both signs, seeded; two ranges: 0.02-0.1 m and 0.1-1 m). Every row
runs the same closed loop on the same linear model: the plant applies
clip(u_0, -2.5, 2.5), the controller is warm started with its shifted previous plan (32).

Rows:
- ``penalty``: our step with the penalty (40)-(41) (w = 1, one Gauss-Newton iteration);
- ``penalty + Armijo``: the same with Armijo backtracking;
- ``active_set``: our step with hard bounds (``bounds="active_set"``);
- ``active_set, weighted e`` / ``penalty + Armijo, w. e``: the same steps with the terminal
  error weighted by a state scaling of the prediction model (velocities times M t_s);
- ``OSQP, same problem``: OSQP on the same linearised terminal-error problem as the
  active-set step, min 1/2 |e + J du|^2 + mu/2 |du|^2 over the box (a reference);
- ``OSQP, tracking QP``: the condensed QP-MPC of the comparison (stage cost Q, r of
  ``LqrWeights``, DARE terminal weight, hard bounds), a different controller.

Columns: the share of samples whose applied command is at the bound, segments settled
(|y_K| < 0.1 mm from some sample until the segment's end, 3 s), the median settling
time of the settled ones, the largest |command| asked for (before the plant's clip),
and for the active set the share of steps whose active set converged within the budget.

    python benches/bounds_regulation.py [--segments 10] [--seconds 3.0]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import rackfeeder as rf
from rackfeeder.baselines.common import discrete_model, lqr_gain
from rackfeeder.baselines.lqr import LqrWeights
from rackfeeder.baselines.qp_mpc import condensed

KAPPA = 0.5
U_MAX = 2.5
M = 25
TS = 0.003
SETTLE_TOL = 1e-4  # |y_K| [m]
MU = 1e-9
# Offset ranges [m]: reachable within a few samples at the bound, and out of reach of
# one horizon (2.5 m/s * 75 ms < 0.19 m) for many samples.
RANGES = ((0.02, 0.1), (0.1, 1.0))


Law = Callable[[np.ndarray], tuple[float, dict[str, float]]]


@dataclass
class Row:
    name: str
    saturated: float
    settled: int
    segments: int
    settle_median: float
    peak_command: float
    converged: float
    errors: int


def offsets(n: int, lo: float, hi: float, seed: int = 14) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(lo, hi, n) * rng.choice([-1.0, 1.0], n)


class Ours:
    """rf.TerminalMpc with a warm start by shifting (32), u_d = 0."""

    def __init__(self, a: np.ndarray, b: np.ndarray, mu: float = MU, **kw: object) -> None:
        self.a, self.b = a, b
        self.mpc = rf.TerminalMpc(4, M, mu=mu, u_min=-U_MAX, u_max=U_MAX, **kw)  # type: ignore[arg-type]
        self.u = np.zeros(M)

    def reset(self) -> None:
        self.u = np.zeros(M)

    def __call__(self, x: np.ndarray) -> tuple[float, dict[str, float]]:
        try:
            v, info = self.mpc.step(x, self.a, self.b, self.u, np.zeros(4))
        except rf.SolverError:
            # A failed factorisation: apply the warm start (the shifted last plan).
            v = self.u
            self.u = rf.TerminalMpc.shift(v, 0.0)
            return float(v[0]), {"converged": 0.0, "error": 1.0}
        self.u = rf.TerminalMpc.shift(v, 0.0)
        return float(v[0]), {"converged": float(info.bounds_converged), "error": 0.0}


class OursWeighted(Ours):
    """``Ours`` with the terminal error weighted: the prediction model in the scaled state
    D x, D = diag(1, 1, tau, tau), tau = M t_s, so that |e|^2 weighs a velocity error as
    the distance it covers in one horizon (a fixed choice, not tuned on these segments)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, **kw: object) -> None:
        tau = M * TS
        self.d = np.array([1.0, 1.0, tau, tau])
        super().__init__(np.diag(self.d) @ a @ np.diag(1.0 / self.d), self.d * b, **kw)  # type: ignore[arg-type]

    def __call__(self, x: np.ndarray) -> tuple[float, dict[str, float]]:
        return super().__call__(self.d * x)


class _OsqpBox:
    """An OSQP solver of min 1/2 w' H w + q' w over the box lo <= w <= hi (q set per
    sample), with the shifted input u carried between samples."""

    def _setup(self, h: np.ndarray, lo: float, hi: float, **settings: object) -> None:
        import osqp  # type: ignore[import-untyped]
        from scipy import sparse  # type: ignore[import-untyped]

        self.solver = osqp.OSQP()
        self.solver.setup(
            P=sparse.csc_matrix(np.triu(h)),
            q=np.zeros(M),
            A=sparse.identity(M, format="csc"),
            l=lo * np.ones(M),
            u=hi * np.ones(M),
            verbose=False,
            **settings,
        )
        self.u = np.zeros(M)

    def reset(self) -> None:
        self.u = np.zeros(M)


class OsqpSame(_OsqpBox):
    """OSQP on the active-set step's linearised problem (same objective, same box)."""

    def __init__(self, a: np.ndarray, b: np.ndarray) -> None:
        self.a, self.b = a, b
        # J: column i is A^(M-1-i) b.
        cols, c = [], b.copy()
        for _ in range(M):
            cols.append(c)
            c = a @ c
        self.jac = np.array(cols[::-1]).T
        self.am = np.linalg.matrix_power(a, M)
        h = self.jac.T @ self.jac + MU * np.eye(M)
        self._setup(h, -1.0, 1.0, eps_abs=1e-10, eps_rel=1e-10, max_iter=20000, polishing=True)

    def __call__(self, x: np.ndarray) -> tuple[float, dict[str, float]]:
        e = self.am @ x + self.jac @ self.u
        self.solver.update(q=self.jac.T @ e, l=-U_MAX - self.u, u=U_MAX - self.u)
        res = self.solver.solve(raise_error=False)
        ok = res.info.status_val in (1, 2) and res.x is not None
        du = np.asarray(res.x) if ok else np.zeros(M)
        v = np.clip(self.u + du, -U_MAX, U_MAX)
        self.u = np.concatenate([v[1:], [0.0]])
        return float(v[0]), {"converged": float(res.info.status_val == 1)}


class OsqpTracking(_OsqpBox):
    """The comparison's condensed tracking QP-MPC (Q, r, DARE terminal weight)."""

    def __init__(self, p: rf.Params, a: np.ndarray, b: np.ndarray) -> None:
        w = LqrWeights()
        q = w.q(p, KAPPA)
        _, p_term = lqr_gain(a, b, q, w.r)
        qbar = np.kron(np.eye(M), q)
        qbar[-4:, -4:] = p_term
        phi, gamma = condensed(a, b, M)
        gq = gamma.T @ qbar / w.r
        h = gq @ gamma + np.eye(M)
        self.f_x0 = gq @ phi
        self._setup(
            h,
            -U_MAX,
            U_MAX,
            eps_abs=1e-7,
            eps_rel=1e-7,
            max_iter=4000,
            warm_starting=True,
            polishing=False,
        )

    def __call__(self, x: np.ndarray) -> tuple[float, dict[str, float]]:
        self.solver.update(q=self.f_x0 @ x)
        self.solver.warm_start(x=self.u)
        res = self.solver.solve(raise_error=False)
        ok = res.info.status_val in (1, 2) and res.x is not None
        u = np.clip(np.asarray(res.x), -U_MAX, U_MAX) if ok else self.u
        self.u = np.concatenate([u[1:], [0.0]])
        return float(u[0]), {"converged": float(res.info.status_val == 1)}


def run(
    name: str,
    law: Ours | OursWeighted | OsqpSame | OsqpTracking,
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    starts: np.ndarray,
    steps: int,
) -> Row:
    saturated = total = settled = 0
    settle_times: list[float] = []
    peak = 0.0
    converged: list[float] = []
    errors = 0
    for y0 in starts:
        law.reset()
        x = np.array([y0, 0.0, 0.0, 0.0])
        last_outside = -1
        for k in range(steps):
            u, diag = law(x)
            converged.append(diag["converged"])
            errors += int(diag.get("error", 0.0))
            peak = max(peak, abs(u))
            u_applied = float(np.clip(u, -U_MAX, U_MAX))
            saturated += abs(u_applied) >= U_MAX * (1.0 - 1e-9)
            total += 1
            x = a @ x + b * u_applied
            if abs(float(c @ x)) >= SETTLE_TOL or not np.all(np.isfinite(x)):
                last_outside = k
        if last_outside < steps - 1:
            settled += 1
            settle_times.append((last_outside + 1) * TS)
    return Row(
        name,
        saturated / total,
        settled,
        len(starts),
        float(np.median(settle_times)) if settle_times else float("nan"),
        peak,
        float(np.mean(converged)),
        errors,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--segments", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    p = rf.Params.lab_rig()
    a, b = discrete_model(p, KAPPA, TS, "euler")
    b = np.asarray(b, dtype=float).reshape(-1)
    c = np.asarray(rf.model.state_space(p, KAPPA)[2], dtype=float).reshape(-1)
    steps = int(round(args.seconds / TS))
    for lo, hi in RANGES:
        starts = offsets(args.segments, lo, hi)
        laws: list[tuple[str, Ours | OursWeighted | OsqpSame | OsqpTracking]] = [
            ("penalty", Ours(a, b)),
            ("penalty, mu 1e-6", Ours(a, b, mu=1e-6)),
            ("penalty + Armijo", Ours(a, b, mu=1e-6, armijo=True)),
            ("active_set", Ours(a, b, bounds="active_set")),
            ("active_set, 8 passes", Ours(a, b, bounds="active_set", active_set_passes=8)),
            ("active_set, mu 1e-6", Ours(a, b, mu=1e-6, bounds="active_set")),
            ("active_set, weighted e", OursWeighted(a, b, bounds="active_set")),
            ("penalty + Armijo, w. e", OursWeighted(a, b, mu=1e-6, armijo=True)),
            ("OSQP, same problem", OsqpSame(a, b)),
            ("OSQP, tracking QP", OsqpTracking(p, a, b)),
        ]
        print()
        print(
            f"regulation, n = 4, kappa = {KAPPA}, |u| <= {U_MAX} m/s, M = {M}, t_s = {TS} s, "
            f"mu = {MU} unless stated, {args.segments} segments of {args.seconds} s, "
            f"offsets {np.round(starts, 3).tolist()} m"
        )
        print(
            f"| {'row':<22} | saturated | settled | settling median [s] | peak command [m/s] "
            "| solver converged | solver errors |"
        )
        print(
            f"|{'-' * 24}|-----------|---------|---------------------|--------------------|"
            "------------------|---------------|"
        )
        for name, law in laws:
            r = run(name, law, a, b, c, starts, steps)
            conv = "-" if name.startswith("penalty") else f"{100 * r.converged:.1f} %"
            print(
                f"| {r.name:<22} | {100 * r.saturated:7.1f} % | {r.settled:>3} / {r.segments:<2}"
                f"| {r.settle_median:19.3f} | {r.peak_command:18.3f} | {conv:>16} "
                f"| {r.errors:>13} |"
            )


if __name__ == "__main__":
    main()
