"""The entry point :func:`fit`: the three fits of the package docs in turn."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rackfeeder._rackfeeder import Params
from rackfeeder.identify.errors import LogError, NotIdentifiableError
from rackfeeder.identify.lags import LAG_PARAMS, LagFit, delay_from, fit_lag
from rackfeeder.identify.log import Log, as_log
from rackfeeder.identify.modal import ModalEstimate, decay_windows, modal_estimates
from rackfeeder.identify.report import Fit
from rackfeeder.identify.structural import fit_structural

DEFAULT_FREE = ("T_1y", "T_1x", "E", "k_d", "m_K")
FIXED_PARAMS = ("l", "g")  # geometry and gravity are not identified


def fit(
    log: Log | Mapping[str, Any] | str | os.PathLike[str],
    nominal: Params | None = None,
    free: Sequence[str] = DEFAULT_FREE,
    *,
    delay: int | None = None,
    modes: int = 3,
    settle: float = 1.0,
    min_decay: float = 2.0,
    hold_tol: float = 1e-9,
    min_snr: float = 20.0,
    max_rel_stderr: float = 0.25,
    min_rows: int = 200,
) -> Fit:
    """Identify the ``free`` parameters from ``log`` (a :class:`Log`, a
    mapping of columns or a CSV path), starting from ``nominal`` (default
    ``Params.lab_rig()``), which also supplies every fixed parameter.

    ``delay``: the measurement delay in samples; None = from the ``t_meas``
    column if present, else estimated (0..5 samples, least residual of the lag
    fit). ``modes``: Ritz functions of the structural model. ``settle``,
    ``min_decay``, ``hold_tol``: free-decay window detection
    (:func:`decay_windows`); ``min_snr``: windows whose amplitude is below this
    multiple of the fit residual are not used; ``max_rel_stderr``: a free
    parameter with a larger relative standard error is reported as not
    identifiable."""
    log = as_log(log)
    p0 = Params.lab_rig() if nominal is None else nominal
    free = tuple(dict.fromkeys(free))
    known = Params.names()
    for k in free:
        if k not in known:
            raise ValueError(f"unknown parameter {k!r} in free (known: {', '.join(known)})")
        if k in FIXED_PARAMS:
            raise ValueError(f"{k} cannot be identified (geometry/gravity are fixed)")
    if len(log) < min_rows:
        raise LogError(f"log too short: {len(log)} rows, at least {min_rows} needed")
    ts = log.ts
    if not ts > 0:
        raise LogError("the time column t does not increase")
    notes: list[str] = []
    lags: dict[str, LagFit] = {}
    for k in free:
        if k in LAG_PARAMS:
            lags[k] = fit_lag(log, k, delay=delay, max_rel_stderr=max_rel_stderr)
    d_used, src = delay_from(log, ts, delay)
    if d_used is None:
        d_used = next(iter(lags.values())).delay if lags else 1
        src = "estimated by the lag fit" if lags else "assumed (1 sample)"
    struct_names = [k for k in free if k not in LAG_PARAMS]
    est: list[ModalEstimate] = []
    est, skipped = modal_estimates(
        log, l=p0.l, delay=d_used, min_snr=min_snr, settle=settle, min_decay=min_decay,
        hold_tol=hold_tol,
    )  # fmt: skip
    notes += skipped
    notes.append(f"measurement delay {d_used} samples ({src})")
    notes += _lag_adequacy(log, lags, decay_windows(
        log, l=p0.l, delay=d_used, settle=settle, min_decay=min_decay, hold_tol=hold_tol
    ))  # fmt: skip
    structural = None
    if struct_names:
        if not est:
            raise NotIdentifiableError(
                struct_names,
                "no excited free-decay window (v_S = v_K = 0 held for "
                f"{settle + min_decay:g} s or more after exciting the beam)"
                + (f"; skipped: {'; '.join(skipped)}" if skipped else ""),
            )
        structural = fit_structural(
            p0, struct_names, est, modes=modes, max_rel_stderr=max_rel_stderr
        )
    values = {k: lf.T for k, lf in lags.items()}
    stderr = {k: lf.stderr for k, lf in lags.items()}
    if structural is not None:
        values.update(structural.values)
        stderr.update(structural.stderr)
    params = p0.replace(**values) if values else p0
    return Fit(params, p0, free, {k: stderr[k] for k in free}, lags, est, structural, notes, modes)


def _lag_adequacy(
    log: Log, lags: Mapping[str, LagFit], windows: Sequence[tuple[int, int, int]]
) -> list[str]:
    """Notes when a lag fit's residual is far above the position sensors'
    noise, estimated as the median std of the positions at rest (the
    free-decay windows)."""
    out = []
    for name, lf in lags.items():
        col = LAG_PARAMS[name][1]
        noise = [float(np.std(log[col][a:b])) for a, b, _ in windows]
        if not noise:
            continue
        floor = float(np.median(noise))
        if floor > 0 and lf.rms > 4 * floor:
            out.append(
                f"{name}: the lag fit's rms residual {1e6 * lf.rms:.1f} um is "
                f"{lf.rms / floor:.0f} x the {col} noise at rest ({1e6 * floor:.1f} um): the "
                "drive may not be a first-order lag (eq. 9/14); T is then an equivalent lag"
            )
    return out
