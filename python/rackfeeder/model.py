"""The kappa-scheduled design model of the paper, section 2 and 4.4.

All functions take an :class:`rackfeeder.Params`, the normalised cage height
``kappa`` in [0, 1] (eq. 1) where relevant, and return numpy float64 arrays.
Horizontal state ``x_y = [y_S, v_1, y_S', v_1']``, vertical ``[x_K, x_K']``.

- :func:`mass_damping_stiffness` -- M, D, K of eq. (5)-(7), shape (2, 2) each.
- :func:`velocity_controlled_matrices` -- M_y, D_y of eq. (10)-(11).
- :func:`state_space` -- A_y (4, 4), b_y (4,) of eq. (13) and c_y (4,) of (43).
- :func:`vertical_state_space` -- A_x (2, 2), b_x (2,) of eq. (15).
- :func:`discretize` -- Euler (42) or exact zero-order hold.
- :func:`transfer_function` -- numerator b0..b2, denominator a0..a4 of (44),
  ascending powers of s, a4 = 1.
- :func:`feedforward_gains` -- k_V0..k_V4 by coefficient comparison (45)-(47).
- :func:`desired_state` -- x_d (53), u_d (48) and du_d/dt from y_Kd and its
  derivatives 1..5, at frozen kappa.
- :func:`first_mode` -- first bending frequency [Hz] and damping ratio of A_y.
"""

from rackfeeder._rackfeeder import (
    desired_state,
    discretize,
    feedforward_gains,
    first_mode,
    mass_damping_stiffness,
    state_space,
    transfer_function,
    velocity_controlled_matrices,
    vertical_state_space,
)

__all__ = [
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
