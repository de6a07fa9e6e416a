"""Latency of TerminalMpc.step through the binding (pytest-benchmark).

Skipped by default (pyproject addopts has --benchmark-skip); run with

    pytest tests/test_bench_mpc.py --benchmark-only

and compare with the Rust figures of `cargo bench -p rf-benches --bench mpc_step`
(same problem: n = 4, t_s = 3 ms) to see the binding's overhead: argument
conversion, writing A (and the M stage matrices for LPV) into the model,
releasing the GIL, allocating the returned array and the info object.
"""

from __future__ import annotations

import numpy as np
import pytest

import rackfeeder as rf

pytest.importorskip("pytest_benchmark")

TS = 0.003


def plant(kappa: float) -> tuple[np.ndarray, np.ndarray]:
    t1, zeta = 0.05, 0.02
    w = 2 * np.pi * (3.0 - kappa)
    alpha = 0.5 + 0.5 * kappa
    ac = np.array(
        [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -1 / t1, 0], [0, -w * w, alpha / t1, -2 * zeta * w]]
    )
    return np.eye(4) + TS * ac, TS * np.array([0, 0, 1 / t1, -alpha / t1])


@pytest.mark.bench
@pytest.mark.parametrize("m", [25, 100, 200])
@pytest.mark.parametrize("lpv", [False, True], ids=["lti", "lpv"])
def test_bench_step(benchmark, m: int, lpv: bool) -> None:  # type: ignore[no-untyped-def]
    pairs = [plant(i / (m - 1)) for i in range(m)]
    a = np.array([p[0] for p in pairs]) if lpv else pairs[0][0]
    b = np.array([p[1] for p in pairs]) if lpv else pairs[0][1]
    x0 = np.array([0.0, 0.001, 0.2, -0.1])
    xd = np.array([0.05 * m * TS, 0.0, 0.0, 0.0])
    u = np.zeros(m)
    mpc = rf.TerminalMpc(n=4, horizon=m)
    v, info = benchmark(mpc.step, x0, a, b, u, xd)
    assert v.shape == (m,) and info.cost_after < info.cost_before
