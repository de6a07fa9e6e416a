"""Figures mirroring the paper's Fig. 4-8 (matplotlib, written to files)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from rackfeeder.simulation import SimResult  # noqa: E402


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig4_trajectories(res: SimResult, path: Path) -> Path:
    """Desired and actual positions and velocities of the cage (Fig. 4)."""
    fig, ax = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    ax[0, 0].plot(res.t, res.y_Kd, "k--", label="$y_{Kd}$")
    ax[0, 0].plot(res.t, res.y_K, label="$y_K$")
    ax[0, 0].set_ylabel("horizontal position [m]")
    ax[0, 1].plot(res.t, res.x_Kd, "k--", label="$x_{Kd}$")
    ax[0, 1].plot(res.t, res.x_K, label="$x_K$")
    ax[0, 1].set_ylabel("vertical position [m]")
    ax[1, 0].plot(res.t, res.y_K_dot)
    ax[1, 0].set_ylabel("horizontal velocity [m/s]")
    ax[1, 1].plot(res.t, res.x_K_dot)
    ax[1, 1].set_ylabel("vertical velocity [m/s]")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    for a in ax[1]:
        a.set_xlabel("t [s]")
    ax[0, 0].legend()
    ax[0, 1].legend()
    return _save(fig, path)


def fig5_6_errors(runs: dict[str, SimResult], path: Path) -> Path:
    """Tracking errors e_y (Fig. 5) and e_x (Fig. 6) of several controllers."""
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for name, r in runs.items():
        ax[0].plot(r.t, 1e3 * r.e_y, label=name, lw=1)
        ax[1].plot(r.t, 1e3 * r.e_x, label=name, lw=1)
    ax[0].set_ylabel("$e_y$ [mm]")
    ax[1].set_ylabel("$e_x$ [mm]")
    ax[1].set_xlabel("t [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    return _save(fig, path)


def fig7_bending(res: SimResult, path: Path) -> Path:
    """Desired against actual bending deflection v_1 (Fig. 7)."""
    fig, ax = plt.subplots(figsize=(10, 3.5))
    ax.plot(res.t, 1e3 * res.v_1d, "k--", label="$v_{1d}$")
    ax.plot(res.t, 1e3 * res.v_1, label="$v_1$", lw=1)
    ax.set_ylabel("tip deflection [mm]")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def fig8_disturbance(on: SimResult, off: SimResult, t_on: float, path: Path) -> Path:
    """Decay of a deflected beam with and without control (Fig. 8)."""
    fig, ax = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    ax[0].plot(off.t, 1e3 * off.v_1, label="control off", lw=1)
    ax[0].plot(on.t, 1e3 * on.v_1, label=f"control on at {t_on:g} s", lw=1)
    ax[0].axvline(t_on, color="k", ls=":")
    ax[0].set_ylabel("$v_1$ [mm]")
    ax[0].legend()
    ax[1].plot(on.t, on.u_y, lw=1)
    ax[1].set_ylabel("$v_S$ command [m/s]")
    ax[1].set_xlabel("t [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return _save(fig, path)
