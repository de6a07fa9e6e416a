"""The sweep file: a run file (``rackfeeder simulate --config``, the daemon's schema) plus a
``[sweep]`` section.

```toml
[params]                       # the controller's design parameters (file = "rig.toml", overrides)
[plant_params]                 # optional: the nominal plant (the box is around it)
m_K = 7.5
[trajectory]
source = "paper"               # a named scenario, or waypoints / csv as in the daemon's file
[controller]                   # applied to every case
preset = "robust"
[plant]
kind = "truth"

[sweep]
box = { m_K = [0.75, 2.0], E = [0.95, 1.05] }   # factors of the nominal value; or
# grid = { m_K = [0.8, 1.0, 1.25], "controller.horizon" = [35, 50] }
corners = true                 # box: the 2^d corners (default true)
samples = 100                  # box: uniform random points (default 0)
sample_seed = 0                # box: seed of the random points
seeds = 3                      # noise seeds per point: an int n (0..n-1) or a list
backend = "processes"          # serial | processes | ray
workers = 2                    # default: all CPUs
address = "auto"               # ray: the cluster to join (default: a local Ray)
heatmap = ["m_K", "E"]         # the two swept keys of the heat map (default: the first two)
metric = "max_abs_e_y_motion"  # the metric of the worst case, heat map and histogram

[sweep.bounds]                 # a case passes if each metric <= its bound (SI units)
max_abs_e_y_motion = 2e-3
```
Unknown keys and bad values are errors naming the key.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rackfeeder import runconfig
from rackfeeder.simulation import ControllerConfig, PlantConfig
from rackfeeder.sweep.cases import SCENARIOS, Case, box, grid
from rackfeeder.sweep.runner import BACKENDS
from rackfeeder.sweep.table import METRIC_COLUMNS

_SWEEP_KEYS = (
    "box",
    "grid",
    "corners",
    "samples",
    "sample_seed",
    "seeds",
    "backend",
    "workers",
    "address",
    "heatmap",
    "metric",
    "bounds",
)


@dataclass(frozen=True)
class SweepFile:
    """A parsed sweep file: its cases and how to run and judge them."""

    path: Path
    cases: list[Case]
    swept: list[str]
    backend: str = "processes"
    workers: int | None = None
    address: str | None = None
    heatmap: list[str] = field(default_factory=list)
    metric: str = "max_abs_e_y_motion"
    bounds: dict[str, float] = field(default_factory=dict)
    text: str = ""


def _err(path: Path, key: str, msg: str) -> ValueError:
    return ValueError(f"{path}: [sweep] {key}: {msg}")


def _int(path: Path, key: str, v: Any, minimum: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise _err(path, key, f"{v!r} is not an int >= {minimum}")
    return v


def _bounds(path: Path, table: Any) -> dict[str, float]:
    if not isinstance(table, dict):
        raise _err(path, "bounds", "expected a table [sweep.bounds]")
    out = {}
    for k, v in table.items():
        if k not in METRIC_COLUMNS:
            raise ValueError(
                f"{path}: [sweep.bounds]: unknown metric {k!r}; "
                f"expected one of {', '.join(METRIC_COLUMNS)}"
            )
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise ValueError(f"{path}: [sweep.bounds] {k} = {v!r}: expected a positive number")
        out[k] = float(v)
    return out


def _without_sweep(text: str) -> str:
    """The file's text with its ``[sweep]`` and ``[sweep.*]`` tables blanked out (line
    numbers kept, so the run file's errors point at the right line)."""
    out, skip = [], False
    for line in text.splitlines():
        head = line.strip()
        if head.startswith("[") and not head.startswith("[["):
            name = head.strip("[]").split("#")[0].strip().strip("]").strip()
            skip = name == "sweep" or name.startswith("sweep.")
        out.append("" if skip else line)
    return "\n".join(out) + "\n"


def load(path: str | Path) -> SweepFile:
    """Parses the sweep file at ``path`` into its cases (no run yet)."""
    path = Path(path)
    try:
        text = path.read_text()
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: {e}") from e
    if "sweep" not in doc or not isinstance(doc["sweep"], dict):
        raise ValueError(f"{path}: no [sweep] section")
    s = dict(doc.pop("sweep"))
    unknown = sorted(set(s) - set(_SWEEP_KEYS))
    if unknown:
        raise _err(path, unknown[0], f"unknown key; expected one of {', '.join(_SWEEP_KEYS)}")
    # Everything but [sweep] is a run file, read by the daemon's own parser.
    run = runconfig.load_run(path, _without_sweep(text))
    design = run["params"]
    nominal = run["plant_params"] if run["plant_params"] is not None else design
    # A named scenario travels to the workers by name; any other plan as the trajectory.
    traj_table = doc.get("trajectory", {})
    source = traj_table.get("source", "paper")
    named = source in SCENARIOS and set(traj_table) <= {"source"}
    scenario: Any = source if named else run["traj"]
    controller: ControllerConfig = run["controller"]
    plant: PlantConfig = run["plant"]
    seeds: Any = s.get("seeds", [plant.seed])
    if isinstance(seeds, int):
        seeds = list(range(_int(path, "seeds", seeds, 1)))
    if not isinstance(seeds, list):
        raise _err(path, "seeds", f"{seeds!r}: expected an int or a list of ints")
    common: dict[str, Any] = dict(
        seeds=seeds, params=design, controller=controller, plant=plant, scenario=scenario
    )
    if ("box" in s) == ("grid" in s):
        raise _err(path, "box", "give exactly one of box = {...} or grid = {...}")
    kind = "box" if "box" in s else "grid"
    ranges = s[kind]
    if not isinstance(ranges, dict):
        raise _err(path, kind, f"expected a table, got {ranges!r}")
    try:
        if kind == "box":
            corners = s.get("corners", True)
            if not isinstance(corners, bool):
                raise _err(path, "corners", f"{corners!r} is not true or false")
            cases = box(
                nominal,
                {k: tuple(v) if isinstance(v, list) else v for k, v in ranges.items()},
                corners=corners,
                samples=_int(path, "samples", s.get("samples", 0), 0),
                seed=_int(path, "sample_seed", s.get("sample_seed", 0), 0),
                **common,
            )
        else:
            for k in ("corners", "samples", "sample_seed"):
                if k in s:
                    raise _err(path, k, "only for box sweeps")
            cases = grid(nominal, ranges, **common)
    except ValueError as e:
        if str(e).startswith(str(path)):
            raise
        raise _err(path, kind, str(e)) from e
    backend = s.get("backend", "processes")
    if backend not in BACKENDS:
        raise _err(path, "backend", f"{backend!r}; expected one of {', '.join(BACKENDS)}")
    workers = None if "workers" not in s else _int(path, "workers", s["workers"], 1)
    address = s.get("address")
    if address is not None and not isinstance(address, str):
        raise _err(path, "address", f"{address!r} is not a string")
    swept = list(ranges)
    heatmap = s.get("heatmap", swept[:2])
    if not (isinstance(heatmap, list) and all(h in swept for h in heatmap) and len(heatmap) <= 2):
        raise _err(path, "heatmap", f"{heatmap!r}: expected two of the swept keys {swept}")
    metric = s.get("metric", "max_abs_e_y_motion")
    if metric not in METRIC_COLUMNS:
        raise _err(path, "metric", f"{metric!r}; expected one of {', '.join(METRIC_COLUMNS)}")
    return SweepFile(
        path=path,
        cases=cases,
        swept=swept,
        backend=backend,
        workers=workers,
        address=address,
        heatmap=heatmap,
        metric=metric,
        bounds=_bounds(path, s.get("bounds", {})),
        text=text,
    )
