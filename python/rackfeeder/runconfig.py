"""``rackfeeder simulate --config run.toml``: a closed-loop run described in TOML.

```toml
seed = 0
params = "rig.toml"          # or an inline table [params] with all 13 fields; default lab_rig
plant_params = { m_K = 7.5 } # optional: changes to the plant's parameters (model mismatch)

[trajectory]
scenario = "paper"           # or: waypoints = [[0.0, 0.45], [1.5, 1.53]], dwell = 1.0,
                             #     limits = { v_y = 2.0, a_y = 6.0, ... }, csv = "plan.csv"

[controller]                 # any field of rackfeeder.ControllerConfig
horizon = 35
scheduling = "frozen"

[plant]                      # any field of rackfeeder.PlantConfig
noise = false
delay_steps = 0
```
Unknown keys are errors naming the key.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import rackfeeder as rf

_TOP = {"seed", "params", "plant_params", "trajectory", "controller", "plant"}


def _dataclass_from(cls: type, table: dict[str, Any], section: str) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - names)
    if unknown:
        raise ValueError(
            f"[{section}]: unknown key {unknown[0]!r}; expected one of {', '.join(sorted(names))}"
        )
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    return cls(**kw)


def _params(value: Any, base_dir: Path) -> rf.Params:
    if value is None:
        return rf.Params.lab_rig()
    if isinstance(value, str):
        return rf.Params.from_toml(base_dir / value)
    if isinstance(value, dict):
        return rf.Params(**value) if len(value) == 13 else rf.Params.lab_rig().replace(**value)
    raise ValueError(f"params must be a file name or a table, got {value!r}")


def _trajectory(t: dict[str, Any], p: rf.Params, base_dir: Path) -> rf.Trajectory:
    known = {"scenario", "waypoints", "dwell", "limits", "csv", "ts"}
    unknown = sorted(set(t) - known)
    if unknown:
        raise ValueError(f"[trajectory]: unknown key {unknown[0]!r}")
    ts = float(t.get("ts", rf.TS_DEFAULT))
    if "csv" in t:
        return rf.read_trajectory_csv(base_dir / t["csv"])
    if t.get("scenario") == "paper":
        return rf.scenarios.paper(p, ts=ts)
    if "scenario" in t:
        raise ValueError(f"[trajectory]: unknown scenario {t['scenario']!r} (expected 'paper')")
    if "waypoints" not in t:
        raise ValueError("[trajectory]: give scenario, waypoints or csv")
    limits = rf.Limits(**t["limits"]) if "limits" in t else None
    return rf.plan_moves(
        [tuple(w) for w in t["waypoints"]], limits=limits, dwell=t.get("dwell", 1.0), ts=ts
    )


def run_from_toml(path: str | Path) -> rf.SimResult:
    """Loads the run file at ``path`` and simulates it."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: {e}") from e
    unknown = sorted(set(doc) - _TOP)
    if unknown:
        raise ValueError(f"{path}: unknown key {unknown[0]!r}; expected one of {sorted(_TOP)}")
    base = path.parent
    p = _params(doc.get("params"), base)
    plant_params = p.replace(**doc["plant_params"]) if "plant_params" in doc else None
    traj = _trajectory(doc.get("trajectory", {"scenario": "paper"}), p, base)
    ctrl = _dataclass_from(rf.ControllerConfig, doc.get("controller", {}), "controller")
    plant = _dataclass_from(rf.PlantConfig, doc.get("plant", {}), "plant")
    return rf.simulate(
        traj,
        params=p,
        plant_params=plant_params,
        controller=ctrl,
        plant=plant,
        seed=int(doc.get("seed", 0)),
    )
