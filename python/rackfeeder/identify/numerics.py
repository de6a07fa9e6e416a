"""Linear least squares, covariances and finite-difference Jacobians shared by
the fits (the nonlinear optimisers are scipy.optimize's)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rackfeeder.identify.log import FloatArray


def lstsq(X: FloatArray, y: FloatArray) -> FloatArray:
    """Least squares by the normal equations without BLAS (few columns)."""
    G = np.einsum("ij,ik->jk", X, X)
    return np.asarray(np.linalg.solve(G, np.einsum("ij,i->j", X, y)), dtype=np.float64)


def covariance(J: FloatArray, ssr: float, scale: bool = True) -> FloatArray:
    """(J^T J)^-1, times the residual variance ssr / (n - p) if ``scale``."""
    n, k = J.shape
    cov = np.asarray(np.linalg.pinv(J.T @ J), dtype=np.float64)
    if scale:
        cov *= ssr / max(n - k, 1)
    return cov


def jacobian(fun: Callable[[FloatArray], FloatArray], x: FloatArray, h: float = 1e-6) -> FloatArray:
    """Central-difference Jacobian of ``fun`` at ``x`` with absolute step ``h``."""
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.column_stack(cols)
