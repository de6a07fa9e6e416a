"""The kappa-scheduled design model of the paper, section 2 and 4.4.

All functions take an :class:`rackfeeder.Params`, the normalised cage height
``kappa`` in [0, 1] (eq. 1) where relevant, and return numpy float64 arrays.
Horizontal state ``x_y = [y_S, v_1, y_S', v_1']``, vertical ``[x_K, x_K']``.

Every kappa-dependent function takes ``cage_inertia="paper" | "energy"``: the
cage term of m22 in eq. (5) as printed (the default, the paper's figures) or
consistent with the kinetic energy (the model the recommended controller
uses; see ``rf_model::CageInertia``).

- :func:`mass_damping_stiffness` -- M, D, K of eq. (5)-(7), shape (2, 2) each.
- :func:`velocity_controlled_matrices` -- M_y, D_y of eq. (10)-(11).
- :func:`state_space` -- :class:`StateSpace` ``(A, B, C, D)``: A_y (4, 4),
  b_y as B (4, 1) of eq. (13), c_y as C (1, 4) of (43), D = 0 (1, 1)
  (the python-control / scipy.signal convention).
- :func:`vertical_state_space` -- A_x (2, 2), b_x (2,) of eq. (15).
- :func:`discretize` -- Euler (42) or exact zero-order hold of (A, b (n,)).
- :func:`transfer_function` -- numerator b0..b2, denominator a0..a4 of (44),
  ascending powers of s, a4 = 1.
- :func:`feedforward_gains` -- k_V0..k_V4 by coefficient comparison (45)-(47).
- :func:`desired_state` -- x_d (53), u_d (48) and du_d/dt from y_Kd and its
  derivatives 1..5, at frozen kappa.
- :func:`first_mode` -- first bending frequency [Hz] and damping ratio of A_y.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from rackfeeder import _rackfeeder
from rackfeeder._rackfeeder import (
    Params,
    desired_state,
    discretize,
    feedforward_gains,
    first_mode,
    mass_damping_stiffness,
    transfer_function,
    velocity_controlled_matrices,
    vertical_state_space,
)

CageInertia = Literal["paper", "energy"]
"""The cage term of m22: ``"paper"`` (eq. 5 as printed) or ``"energy"``."""


class StateSpace(NamedTuple):
    """The horizontal axis at one kappa, x' = A x + B v_S, y_K = C x + D v_S.

    Units: state [m, m, m/s, m/s], input v_S [m/s], output y_K [m].
    """

    A: npt.NDArray[np.float64]
    """A_y of eq. (13), shape (4, 4) [1/s, 1/s^2]."""
    B: npt.NDArray[np.float64]
    """b_y of eq. (13), shape (4, 1)."""
    C: npt.NDArray[np.float64]
    """c_y of eq. (43) as a row, shape (1, 4)."""
    D: npt.NDArray[np.float64]
    """Feedthrough, zero, shape (1, 1)."""


def state_space(p: Params, kappa: float, *, cage_inertia: CageInertia = "paper") -> StateSpace:
    """A_y, b_y of eq. (13) and c_y of (43) at ``kappa`` as ``(A, B, C, D)``."""
    return StateSpace(*_rackfeeder.state_space(p, kappa, cage_inertia=cage_inertia))


__all__ = [
    "CageInertia",
    "StateSpace",
    "desired_state",
    "discretize",
    "feedforward_gains",
    "first_mode",
    "mass_damping_stiffness",
    "state_space",
    "transfer_function",
    "velocity_controlled_matrices",
    "vertical_state_space",
]
