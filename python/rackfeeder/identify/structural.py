"""3. The structural parameters (default E, k_d, m_K) from the kappa-dependence
of the first mode through the truth plant's model, see the package docs."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rackfeeder._rackfeeder import ParameterError, Params, Plant
from rackfeeder.identify.errors import IdentificationError, NotIdentifiableError
from rackfeeder.identify.log import FloatArray
from rackfeeder.identify.modal import ModalEstimate
from rackfeeder.identify.numerics import covariance, jacobian
from rackfeeder.sensors import SensorConfig


def modal_model(p: Params, kappa: float, modes: int = 3) -> tuple[float, float]:
    """First bending mode (f_1 [Hz], zeta) of the truth plant's clamped-carriage
    model with ``modes`` Ritz functions at frozen kappa: the eigenvalue lambda
    with the smallest |lambda| of [[0, I], [-M^-1 K, -M^-1 D]] built from
    :meth:`rackfeeder.Plant.matrices`; f_1 = |lambda| / (2 pi), zeta =
    -Re(lambda) / |lambda|. (The design model's :func:`rackfeeder.model.first_mode`
    uses the printed eq. (5) instead, which differs for 0 < kappa < 1.)"""
    m = Plant(p, modes=modes, sensors=SensorConfig(noise=False), x_K=0.0).matrices(kappa)
    M, D, K = m["M_qq"], m["D"], m["K"]
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    if lam.size == 0:
        raise IdentificationError("no oscillating mode in the model")
    l1 = lam[np.argmin(np.abs(lam))]
    return float(abs(l1) / (2 * math.pi)), float(-l1.real / abs(l1))


@dataclass(frozen=True)
class StructuralFit:
    names: tuple[str, ...]
    values: dict[str, float]
    stderr: dict[str, float]
    covariance: FloatArray  # of the relative changes ln(theta / theta_nominal)
    chi2: float
    dof: int
    residual_f: FloatArray  # model - measured [Hz]
    residual_zeta: FloatArray  # model - measured


def fit_structural(
    nominal: Params,
    names: Sequence[str],
    est: Sequence[ModalEstimate],
    *,
    modes: int = 3,
    max_rel_stderr: float = 0.25,
    f_floor: float = 1e-4,
    zeta_floor: float = 1e-2,
) -> StructuralFit:
    """Weighted least squares of (f_1, zeta)(kappa) over ``names``.

    Weights 1 / max(stderr, floor x value) (the floors, relative, cover the
    residual model error); parameters as ln(theta / theta_nominal), so they
    stay positive; covariance scaled by max(1, chi^2 / dof)."""
    from scipy.optimize import least_squares  # type: ignore[import-untyped]

    names = tuple(names)
    kap = np.array([e.kappa for e in est])
    fm = np.array([e.f for e in est])
    zm = np.array([e.zeta for e in est])
    wf = np.maximum([e.f_stderr for e in est], f_floor * fm)
    wz = np.maximum([e.zeta_stderr for e in est], zeta_floor * zm)
    if 2 * len(est) < len(names):
        raise NotIdentifiableError(
            names,
            f"{len(est)} free-decay estimate(s) give {2 * len(est)} equations for "
            f"{len(names)} parameters; record free decays at more cage heights",
        )
    nom = np.array([getattr(nominal, k) for k in names])
    big = np.full(2 * len(est), 1e6)

    def params(z: FloatArray) -> Params:
        return nominal.replace(**{k: float(v) for k, v in zip(names, nom * np.exp(z), strict=True)})

    def res(z: FloatArray) -> FloatArray:
        try:
            p = params(z)
            mm = np.array([modal_model(p, k, modes) for k in kap])
        except (ParameterError, IdentificationError, np.linalg.LinAlgError):
            return big
        return np.concatenate([(mm[:, 0] - fm) / wf, (mm[:, 1] - zm) / wz])

    def check(J: FloatArray, cov: FloatArray, z: FloatArray, when: str) -> None:
        colnorm = np.linalg.norm(J, axis=0)
        dead = [k for k, c in zip(names, colnorm, strict=True) if not c > 1e-9 * colnorm.max()]
        if dead or not colnorm.max() > 0:
            raise NotIdentifiableError(
                dead or names,
                f"the first mode at the measured heights kappa = {np.round(kap, 3).tolist()} "
                "does not depend on it",
            )
        rel = np.sqrt(np.maximum(np.diag(cov), 0.0))
        weak = [k for k, s in zip(names, rel, strict=True) if not s < max_rel_stderr]
        if weak:
            detail = ", ".join(f"{k} +-{100 * s:.3g} %" for k, s in zip(names, rel, strict=True))
            corr = cov / np.outer(rel, rel)
            pairs = [
                f"{names[i]}/{names[j]}"
                for i in range(len(names))
                for j in range(i + 1, len(names))
                if abs(corr[i, j]) > 0.99 and (names[i] in weak or names[j] in weak)
            ]
            both = f"; only a combination of {', '.join(pairs)} is determined" if pairs else ""
            raise NotIdentifiableError(
                weak,
                f"{when}: relative standard errors {detail} from free decays at kappa = "
                f"{np.round(kap, 3).tolist()}{both} (E and m_K need kappa near 0 and near 1, "
                "k_d the damping)",
            )

    # Before the fit: is each parameter determined at all at the nominal point?
    z0 = np.zeros(len(names))
    r0 = res(z0)
    if r0 is big:
        raise IdentificationError("the nominal parameters do not give a valid model")
    J0 = jacobian(res, z0)
    check(J0, covariance(J0, 0.0, scale=False), z0, "at the nominal parameters")
    z = least_squares(res, z0, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12).x
    r, J = res(z), jacobian(res, z)
    chi2 = float(r @ r)
    dof = r.size - len(names)
    cov = covariance(J, 0.0, scale=False) * max(1.0, chi2 / dof if dof > 0 else 1.0)
    check(J, cov, z, "after the fit")
    vals = nom * np.exp(z)
    se = vals * np.sqrt(np.diag(cov))
    return StructuralFit(
        names,
        dict(zip(names, vals.tolist(), strict=True)),
        dict(zip(names, se.tolist(), strict=True)),
        cov,
        chi2,
        dof,
        r[: len(est)] * wf,
        r[len(est) :] * wz,
    )
