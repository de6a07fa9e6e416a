"""The result of :func:`rackfeeder.identify.fit`: :class:`Fit`, its text report
and its plots."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rackfeeder._rackfeeder import Params
from rackfeeder.identify.lags import LAG_PARAMS, LagFit
from rackfeeder.identify.log import FloatArray
from rackfeeder.identify.modal import ModalEstimate
from rackfeeder.identify.structural import StructuralFit, modal_model

UNITS = {
    "m_S": "kg", "m_K": "kg", "theta_K": "kg m^2", "m_E": "kg", "rho": "kg/m^3",
    "A": "m^2", "E": "Pa", "I_zB": "m^4", "l": "m", "k_d": "s", "T_1y": "s",
    "T_1x": "s", "g": "m/s^2",
}  # fmt: skip


@dataclass(frozen=True)
class Fit:
    """The result of :func:`fit`."""

    params: Params  # the identified parameters (nominal for the fixed ones), validated
    nominal: Params
    free: tuple[str, ...]
    stderr: dict[str, float]  # per free parameter, same unit as the parameter
    lags: dict[str, LagFit]
    modal: list[ModalEstimate]
    structural: StructuralFit | None
    notes: list[str]
    modes: int

    @property
    def residuals(self) -> dict[str, FloatArray]:
        """Measured - model positions of the lag fits (``"y_S"``, ``"x_K"``),
        model - measured first-mode ``"f_1"`` [Hz] and ``"zeta"`` per height."""
        out: dict[str, FloatArray] = {}
        for name, lf in self.lags.items():
            out[LAG_PARAMS[name][1]] = lf.residual
        if self.structural is not None:
            out["f_1"] = self.structural.residual_f
            out["zeta"] = self.structural.residual_zeta
        return out

    def model_modes(self, params: Params | None = None) -> FloatArray:
        """(kappa, f_1, zeta) of ``params`` (default the identified ones) at the
        measured cage heights, shape (heights, 3)."""
        p = self.params if params is None else params
        return np.array([(e.kappa, *modal_model(p, e.kappa, self.modes)) for e in self.modal])

    def report(self, plots: str | os.PathLike[str] | None = None) -> str:
        """Text tables: nominal vs identified +- standard error, the lag fits
        and the per-height modal estimates. With ``plots`` a folder, also writes
        ``identify_modes.png`` (and ``identify_lags.png``) there."""
        lines = ["Identified parameters (+- one standard error)", ""]
        head = (
            f"{'parameter':<10} {'unit':<7} {'nominal':>13} {'identified':>13} "
            f"{'+- stderr':>11} {'change':>9}"
        )
        lines += [head, "-" * len(head)]
        for k in self.free:
            nom, val, se = getattr(self.nominal, k), getattr(self.params, k), self.stderr[k]
            lines.append(
                f"{k:<10} {UNITS.get(k, ''):<7} {nom:13.6g} {val:13.6g} {se:11.3g} "
                f"{100 * (val / nom - 1):+8.2f}%"
            )
        if self.lags:
            lines += ["", "Drive lags (eq. 9, 14)"]
            for lf in self.lags.values():
                lines.append(
                    f"  {lf.name}: {lf.n} samples, measurement delay {lf.delay} samples "
                    f"({lf.delay_source}), rms residual {1e6 * lf.rms:.2f} um"
                )
        if self.modal:
            lines += [
                "",
                f"First bending mode per cage height (model: truth-plant pencil, N = {self.modes})",
            ]
            h2 = (
                f"{'kappa':>6} {'f_1 meas [Hz]':>18} {'f_1 model':>10} {'zeta meas [%]':>18} "
                f"{'zeta model':>10} {'window [s]':>14}"
            )
            lines += [h2, "-" * len(h2)]
            mm = self.model_modes()
            for e, (_, f, z) in zip(self.modal, mm, strict=True):
                lines.append(
                    f"{e.kappa:6.3f} {e.f:9.4f} +-{e.f_stderr:7.1e} {f:10.4f} "
                    f"{100 * e.zeta:8.4f} +-{100 * e.zeta_stderr:7.1e} {100 * z:10.4f} "
                    f"{e.t_start:7.2f}-{e.t_end:<6.2f}"
                )
            if self.structural is not None:
                s = self.structural
                lines.append(f"  chi^2 = {s.chi2:.3g} for {s.dof} degrees of freedom")
        if self.notes:
            lines += ["", "Notes"] + [f"  {n}" for n in self.notes]
        if plots is not None:
            files = self._plots(Path(plots))
            lines += ["", "Plots: " + ", ".join(str(f) for f in files)]
        return "\n".join(lines)

    def _plots(self, folder: Path) -> list[Path]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        folder.mkdir(parents=True, exist_ok=True)
        files = []
        if self.modal:
            kk = np.linspace(0.0, 1.0, 41)
            fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
            for p, lab, sty in (
                (self.nominal, "nominal", "k--"),
                (self.params, "identified", "C0-"),
            ):
                mm = np.array([modal_model(p, k, self.modes) for k in kk])
                ax[0].plot(kk, mm[:, 0], sty, label=lab)
                ax[1].plot(kk, 100 * mm[:, 1], sty, label=lab)
            ka = [e.kappa for e in self.modal]
            ax[0].errorbar(
                ka,
                [e.f for e in self.modal],
                [e.f_stderr for e in self.modal],
                fmt="C3o",
                label="free decays",
            )
            ax[1].errorbar(
                ka,
                [100 * e.zeta for e in self.modal],
                [100 * e.zeta_stderr for e in self.modal],
                fmt="C3o",
            )
            ax[0].set_ylabel("$f_1$ [Hz]")
            ax[1].set_ylabel(r"$\zeta_1$ [%]")
            ax[1].set_xlabel(r"$\kappa$")
            ax[0].legend()
            for a in ax:
                a.grid(True, alpha=0.3)
            fig.tight_layout()
            files.append(folder / "identify_modes.png")
            fig.savefig(files[-1], dpi=110)
            plt.close(fig)
        if self.lags:
            fig, ax = plt.subplots(
                len(self.lags), 1, figsize=(7, 2.5 * len(self.lags)), squeeze=False
            )
            for a, lf in zip(ax[:, 0], self.lags.values(), strict=True):
                a.plot(1e6 * lf.residual, lw=0.5)
                a.set_ylabel(f"{LAG_PARAMS[lf.name][1]} residual [um]")
                a.set_title(f"{lf.name} = {lf.T:.5g} s +- {lf.stderr:.2g} s", fontsize=9)
                a.grid(True, alpha=0.3)
            ax[-1, 0].set_xlabel("sample")
            fig.tight_layout()
            files.append(folder / "identify_lags.png")
            fig.savefig(files[-1], dpi=110)
            plt.close(fig)
        return files
