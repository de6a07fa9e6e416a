"""The summary and figures of a sweep: worst case, pass fraction, medians,
a heat map over two swept keys and a histogram across seeds."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from rackfeeder.sweep.table import METRIC_COLUMNS

#: Above this many distinct values a heat-map axis is binned.
MAX_CATEGORIES = 12
#: Bins per heat-map axis when binned.
BINS = 10


def column_of(swept_key: str) -> str:
    """The table column of a swept key: ``factor.<name>`` for a parameter."""
    return swept_key if "." in swept_key else f"factor.{swept_key}"


def _values(table: pa.Table, name: str) -> npt.NDArray[np.float64]:
    return np.array([np.nan if v is None else float(v) for v in table.column(name).to_pylist()])


def passed(table: pa.Table, bounds: Mapping[str, float]) -> npt.NDArray[np.bool_]:
    """Per case: no error and every bounded metric <= its bound."""
    ok = np.array([e is None for e in table.column("error").to_pylist()], dtype=bool)
    for k, b in bounds.items():
        v = _values(table, k)
        ok &= np.nan_to_num(v, nan=np.inf) <= b
    return ok


def summary(
    table: pa.Table,
    *,
    bounds: Mapping[str, float],
    metric: str,
    swept: Sequence[str],
    title: str = "sweep",
) -> str:
    """The Markdown summary: counts, pass fraction, medians and maxima, worst case, errors."""
    n = table.num_rows
    errors = [
        (c, e)
        for c, e in zip(
            table.column("case_id").to_pylist(), table.column("error").to_pylist(), strict=True
        )
        if e
    ]
    lines = [f"# {title}", "", f"{n} cases, {n - len(errors)} ran, {len(errors)} failed."]
    if bounds:
        ok = passed(table, bounds)
        crit = ", ".join(f"{k} <= {v:g}" for k, v in bounds.items())
        lines.append(
            f"Pass fraction ({crit}; a failed case fails): {ok.mean():.3f} ({ok.sum()}/{n})."
        )
    lines += ["", "| metric | median | p95 | max |", "|---|---|---|---|"]
    for k in METRIC_COLUMNS:
        v = _values(table, k)
        v = v[np.isfinite(v)]
        if v.size:
            lines.append(
                f"| {k} | {np.median(v):.4g} | {np.percentile(v, 95):.4g} | {v.max():.4g} |"
            )
    moves = [m for ms in table.column("moves").to_pylist() for m in (ms or [])]
    if moves:
        lines += [
            "",
            f"Per move ({len(moves)} moves):",
            "",
            "| metric | median | p95 | max |",
            "|---|---|---|---|",
        ]
        for k in ("max_abs_e_y", "max_abs_e_y_rest", "residual_v_1", "settling_time"):
            mv = np.array([m[k] for m in moves], dtype=float)
            lines.append(
                f"| {k} | {np.median(mv):.4g} | {np.percentile(mv, 95):.4g} | {mv.max():.4g} |"
            )
        unsettled = sum(1 for m in moves if not np.isfinite(m["settling_time"]))
        lines.append(
            f"\n{unsettled} moves do not settle to 0.1 mm before the next (settling_time inf)."
        )
    v = _values(table, metric)
    if np.isfinite(v).any():
        w = int(np.nanargmax(v))
        row = table.slice(w, 1).to_pylist()[0]
        keys = ", ".join(f"{s} = {row[column_of(s)]:.4g}" for s in swept if column_of(s) in row)
        lines += [
            "",
            f"Worst case by {metric}: case {row['case_id']} (seed {row['seed']}; {keys}): "
            f"{metric} = {row[metric]:.4g}.",
        ]
    if errors:
        lines += ["", "Failed cases (first 10):", ""]
        lines += [f"- case {c}: {e}" for c, e in errors[:10]]
    return "\n".join(lines) + "\n"


def _axis(v: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.int64], list[str]]:
    """Cell index per value and the cell labels (distinct values or bins)."""
    distinct = np.unique(v[np.isfinite(v)])
    if distinct.size <= MAX_CATEGORIES:
        idx = np.searchsorted(distinct, v)
        return idx.astype(np.int64), [f"{d:.3g}" for d in distinct]
    edges = np.linspace(distinct[0], distinct[-1], BINS + 1)
    idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, BINS - 1)
    return idx.astype(np.int64), [
        f"{0.5 * (a + b):.3g}" for a, b in zip(edges, edges[1:], strict=False)
    ]


def heatmap(table: pa.Table, keys: Sequence[str], metric: str, path: Path) -> Path:
    """Worst (max) ``metric`` per cell over two swept keys (other keys and seeds pooled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = _values(table, metric)
    fig, ax = plt.subplots(figsize=(6.5, 5))
    if len(keys) == 2:
        ix, lx = _axis(_values(table, column_of(keys[0])))
        iy, ly = _axis(_values(table, column_of(keys[1])))
        cells = np.full((len(ly), len(lx)), np.nan)
        for i, j, val in zip(ix, iy, v, strict=True):
            if np.isfinite(val):
                cells[j, i] = val if np.isnan(cells[j, i]) else max(cells[j, i], val)
        im = ax.imshow(1e3 * cells, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(lx)), lx, rotation=45)
        ax.set_yticks(range(len(ly)), ly)
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1])
        fig.colorbar(im, ax=ax, label=f"max {metric} [mm]")
        ax.set_title(f"worst {metric} per cell")
    else:
        ax.text(0.5, 0.5, "heat map needs two swept keys", ha="center", va="center")
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _spread_across_seeds(table: pa.Table, v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Per point (same settings and factors, differing seeds): max - min of ``v``."""
    keys = [c for c in table.column_names if c.startswith(("factor.", "controller.", "plant."))]
    groups: dict[str, list[float]] = {}
    for key, val in zip(map(repr, table.select(keys).to_pylist()), v, strict=True):
        if np.isfinite(val):
            groups.setdefault(key, []).append(float(val))
    return np.array([max(g) - min(g) for g in groups.values() if len(g) > 1])


def histogram(table: pa.Table, metric: str, path: Path, bound: float | None = None) -> Path:
    """Histogram of ``metric`` over all cases, one step curve per seed (up to 8
    seeds), and, with several seeds per point, of its spread across the seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = 1e3 * _values(table, metric)
    seeds = np.array(table.column("seed").to_pylist())
    ok = np.isfinite(v)
    spread = _spread_across_seeds(table, v)
    fig, axes = plt.subplots(1, 2 if spread.size else 1, figsize=(11 if spread.size else 6.5, 4))
    ax = axes[0] if spread.size else axes
    if ok.any():
        edges = np.histogram_bin_edges(v[ok], bins=30)
        ax.hist(v[ok], bins=edges, color="0.8", label="all seeds")
        distinct = np.unique(seeds[ok])
        if 1 < distinct.size <= 8:
            for s in distinct:
                ax.hist(v[ok & (seeds == s)], bins=edges, histtype="step", label=f"seed {s}")
    if bound is not None:
        ax.axvline(1e3 * bound, color="r", ls="--", label="bound")
    ax.set_xlabel(f"{metric} [mm]")
    ax.set_ylabel("cases")
    ax.legend(fontsize="small")
    if spread.size:
        axes[1].hist(spread, bins=30, color="C0")
        axes[1].set_xlabel(f"{metric}: max - min across seeds of a point [mm]")
        axes[1].set_ylabel("points")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
