"""Parameter identification from experiment logs (drive lags, first bending mode).

>>> import rackfeeder as rf
>>> p = rf.Params.lab_rig()
>>> plant = rf.Plant(p, sensors=rf.SensorConfig(seed=1))
>>> log = rf.experiments.run(plant, rf.experiments.standard_design(p))
>>> fit = rf.identify.fit(log, nominal=p, free=["T_1y", "T_1x", "E", "k_d", "m_K"])
>>> abs(fit.params.m_K / p.m_K - 1) < 0.05
True

Three least-squares problems, each with its covariance from the Jacobian:

1. Drive lags (eq. 9 and 14). The commands are held over a sample (ZOH), so
   T_1 w' + w = u integrates exactly to w_{k+1} = a w_k + (1 - a) u_k,
   y_{k+1} = y_k + t_s u_k + T_1 (1 - a)(w_k - u_k), a = exp(-t_s / T_1). The
   measured positions y_S (x_K) are fitted against this response to the
   logged commands v_S (v_K), delayed by ``delay`` samples, with an initial
   position and velocity per contiguous run (linear, eliminated by variable
   projection; T_1 by a log-grid plus ``scipy.optimize.minimize_scalar``).
2. First bending mode per cage height. Free-decay windows (v_S = v_K = 0 held
   for at least ``min_decay`` s, the first ``settle`` s dropped so that the
   higher, more damped modes have decayed and the carriage has stopped) are
   fitted with c + exp(-sigma t)(A cos w_d t + B sin w_d t) on the gauge
   signal. f_1 = sqrt(w_d^2 + sigma^2) / (2 pi), zeta = sigma / (2 pi f_1),
   i.e. |lambda| and -Re(lambda)/|lambda| of the mode's eigenvalue
   (``scipy.optimize.least_squares``, Levenberg-Marquardt, on (sigma, w)
   with the linear coefficients eliminated).
3. Structural parameters (default E, k_d, m_K) from the kappa-dependence of
   (f_1, zeta), weighted by their standard errors, through the truth plant's
   own model: the clamped-carriage pencil (M_qq(kappa), D, K(kappa)) of
   :class:`rackfeeder.Plant` with ``modes`` Ritz functions (energy-consistent
   m22, *not* the printed eq. (5) of the design model; see
   docs/truth-plant.md), see :func:`modal_model`
   (``scipy.optimize.least_squares``, Levenberg-Marquardt).

Errors are :class:`IdentificationError` (a ValueError): :class:`LogError` for
missing columns, non-finite values and too-short logs,
:class:`NotIdentifiableError` (with ``.parameters``) when the log does not
excite a free parameter enough.


Modules: :mod:`~rackfeeder.identify.log` (log I/O), :mod:`~.lags`, :mod:`~.modal`,
:mod:`~.structural` (the three fits), :mod:`~.pipeline` (:func:`fit`),
:mod:`~.report` (:class:`Fit`, report and plots), :mod:`~.cli`.
"""

from rackfeeder.identify.cli import add_cli_parser, cmd_identify
from rackfeeder.identify.errors import IdentificationError, LogError, NotIdentifiableError
from rackfeeder.identify.lags import LAG_PARAMS, LagFit, fit_lag
from rackfeeder.identify.log import (
    ALIASES,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    FloatArray,
    IntArray,
    Log,
    as_log,
    read_log,
)
from rackfeeder.identify.modal import (
    ModalEstimate,
    decay_windows,
    fit_damped_sinusoid,
    modal_estimates,
)
from rackfeeder.identify.pipeline import DEFAULT_FREE, FIXED_PARAMS, fit
from rackfeeder.identify.report import UNITS, Fit
from rackfeeder.identify.structural import StructuralFit, fit_structural, modal_model

__all__ = [
    "ALIASES",
    "DEFAULT_FREE",
    "FIXED_PARAMS",
    "LAG_PARAMS",
    "OPTIONAL_COLUMNS",
    "REQUIRED_COLUMNS",
    "UNITS",
    "Fit",
    "FloatArray",
    "IdentificationError",
    "IntArray",
    "LagFit",
    "Log",
    "LogError",
    "ModalEstimate",
    "NotIdentifiableError",
    "StructuralFit",
    "add_cli_parser",
    "as_log",
    "cmd_identify",
    "decay_windows",
    "fit",
    "fit_damped_sinusoid",
    "fit_lag",
    "fit_structural",
    "modal_estimates",
    "modal_model",
    "read_log",
]
