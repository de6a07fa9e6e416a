"""TinyMPC (the ``tinympc`` package) next to our MPC step, both timed from Python.

The peer benchmark of ``bounds_regulation.py``: the horizontal design model (13) at
kappa = 0.5 (lab rig, Euler (42), t_s = 3 ms), |v_S| <= 2.5 m/s, regulation to x = 0
from seeded carriage offsets (0.02-0.1 m), the plant applying clip(u_0, -2.5, 2.5);
at horizons M = 25 / 50 / 100.

Rows:
- ``tinympc``: TinyMPC's ADMM on the tracking QP with hard input bounds: stage cost
  x'Qx + r u^2 with the QP-MPC's default weights (``rf.LqrTuning()``, scaled by 1/r,
  the same minimiser), its own infinite-horizon (DARE) terminal weight, warm-started
  by TinyMPC from its previous solution; ``rho`` and ``max_iter`` as given;
- ``mpc active_set`` / ``mpc penalty``: ``rf.TerminalMpc.step`` with hard bounds /
  the penalty (40)-(41), warm-started with its shifted plan (32).

Per row: median / p99 / worst of the call (``set_x0`` + ``solve`` for TinyMPC,
``step`` for ours) in microseconds, ``time.perf_counter`` around the call, both through
Python (the Rust QP-MPC law is timed in Rust: ``benches/qp_mpc_cycle.rs``); segments
settled (|y_K| < 0.1 mm until the segment's end); for TinyMPC the share of solves that
met its tolerances.

TinyMPC is built from source by pip (``pip install --no-deps tinympc``: its scipy
< 1.12 pin would replace the machine's scipy; it runs with the newer one).

    python benches/tinympc_bench.py [--segments 5] [--seconds 1.5] [--rho 1.0]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import rackfeeder as rf
from rackfeeder.baselines.common import discrete_model

KAPPA, U_MAX, TS, MU, SETTLE_TOL = 0.5, 2.5, 0.003, 1e-9, 1e-4
HORIZONS = (25, 50, 100)

Step = Callable[[np.ndarray], tuple[float, bool]]


def tinympc_law(
    a: np.ndarray, b: np.ndarray, m: int, rho: float, max_iter: int, tol: float
) -> Step:
    import tinympc  # type: ignore[import-untyped]

    w = rf.LqrTuning()
    q = np.diag([w.q_y_S, w.q_v_1, w.q_y_S_dot, w.q_v_1_dot]) / w.r
    solver = tinympc.TinyMPC()
    solver.setup(
        a, b.reshape(4, 1), q, np.eye(1), m, rho=rho,
        u_min=-U_MAX * np.ones((1, m - 1)), u_max=U_MAX * np.ones((1, m - 1)),
        max_iter=max_iter, abs_pri_tol=tol, abs_dua_tol=tol, en_input_bound=1,
    )  # fmt: skip

    def step(x: np.ndarray) -> tuple[float, bool]:
        solver.set_x0(x)
        sol = solver.solve()
        return float(sol["controls"][0]), bool(solver._solver.solution.solved)

    return step


def ours(a: np.ndarray, b: np.ndarray, m: int, bounds: str) -> Step:
    mpc = rf.TerminalMpc(4, m, mu=MU, u_min=-U_MAX, u_max=U_MAX, bounds=bounds)  # type: ignore[arg-type]
    u = [np.zeros(m)]

    def step(x: np.ndarray) -> tuple[float, bool]:
        v, _ = mpc.step(x, a, b, u[0], np.zeros(4))
        u[0] = rf.TerminalMpc.shift(v, 0.0)
        return float(v[0]), True

    return step


def run(
    make: Callable[[], Step],
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    starts: np.ndarray,
    steps: int,
) -> tuple[np.ndarray, int, float]:
    times, settled, ok = [], 0, 0
    for y0 in starts:
        law = make()
        x = np.array([y0, 0.0, 0.0, 0.0])
        last_outside = -1
        for k in range(steps):
            t0 = time.perf_counter()
            u, good = law(x)
            times.append(time.perf_counter() - t0)
            ok += good
            x = a @ x + b * float(np.clip(u, -U_MAX, U_MAX))
            if abs(float(c @ x)) >= SETTLE_TOL or not np.all(np.isfinite(x)):
                last_outside = k
        settled += last_outside < steps - 1
    return np.sort(np.array(times)) * 1e6, settled, ok / len(times)


def _quiet_stdout() -> Callable[[str], None]:
    """Sends the process's fd 1 (TinyMPC's C++ prints a line per solve) to /dev/null and
    returns a printer to the original stdout."""
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    return lambda line: os.write(saved, (line + "\n").encode()) and None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--segments", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--rho", type=float, default=1.0)
    ap.add_argument("--max-iter", type=int, default=100)
    ap.add_argument("--tol", type=float, default=1e-6, help="TinyMPC's primal and dual tolerance")
    args = ap.parse_args()
    p = rf.Params.lab_rig()
    a, b = discrete_model(p, KAPPA, TS, "euler")
    b = np.asarray(b, dtype=float).reshape(-1)
    c = np.asarray(rf.model.state_space(p, KAPPA)[2], dtype=float).reshape(-1)
    rng = np.random.default_rng(14)
    starts = rng.uniform(0.02, 0.1, args.segments) * rng.choice([-1.0, 1.0], args.segments)
    steps = int(round(args.seconds / TS))
    out = _quiet_stdout()
    out(
        f"regulation, n = 4, kappa = {KAPPA}, |u| <= {U_MAX} m/s, {args.segments} segments of "
        f"{args.seconds} s, TinyMPC rho = {args.rho}, max_iter = {args.max_iter}, "
        f"tolerances {args.tol}; Python-timed"
    )
    out(
        "| row | M | median [us] | p99 [us] | worst [us] | x ours (active set) | settled | solved |"
    )
    out("|---|---|---|---|---|---|---|---|")
    for m in HORIZONS:
        rows: list[tuple[str, Callable[[], Step]]] = [
            ("mpc active_set", lambda m=m: ours(a, b, m, "active_set")),
            ("mpc penalty", lambda m=m: ours(a, b, m, "penalty")),
            ("tinympc", lambda m=m: tinympc_law(a, b, m, args.rho, args.max_iter, args.tol)),
        ]
        base = None
        for name, make in rows:
            t, settled, solved = run(make, a, b, c, starts, steps)
            med = float(t[len(t) // 2])
            base = base or med
            out(
                f"| {name} | {m} | {med:.1f} | {t[len(t) * 99 // 100]:.1f} | {t[-1]:.1f} "
                f"| {med / base:.1f} | {settled} / {len(starts)} | {100 * solved:.0f} % |"
            )


if __name__ == "__main__":
    main()
