"""Sweep cases and the helpers that build them (:func:`box`, :func:`grid`).

A case is one closed-loop run: controller settings, the controller's design
parameters, the plant's parameters, plant settings, a scenario (by name) or a
trajectory, and a noise seed. Parameter ranges are factors of the nominal
value: ``{"m_K": (0.75, 2.0)}`` sweeps m_K from 0.75 to 2 times nominal.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rackfeeder import scenarios
from rackfeeder._rackfeeder import Params, Trajectory
from rackfeeder.simulation import ControllerConfig, PlantConfig

#: Named scenarios a case can refer to; each builds its trajectory from the
#: controller's design parameters (the beam length l).
SCENARIOS: dict[str, Callable[[Params], Trajectory]] = {"paper": scenarios.paper}


@dataclass(frozen=True)
class Case:
    """One closed-loop run of a sweep.

    ``params`` are the controller's design parameters (``None`` = ``lab_rig``);
    ``plant_params`` the plant's own: a ``Params``, a dict of values that
    replace entries of ``params``, or ``None`` (= ``params``). ``scenario`` is
    a name in :data:`SCENARIOS` or a ``Trajectory``; ``seed`` the noise seed.
    ``factors`` records the swept factors of a :func:`box` or :func:`grid`
    (parameter name -> factor of the nominal value) for the result table.
    """

    case_id: int
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    params: Params | None = None
    plant_params: Params | Mapping[str, float] | None = None
    scenario: str | Trajectory = "paper"
    seed: int = 0
    factors: Mapping[str, float] = field(default_factory=dict, hash=False)

    def design_params(self) -> Params:
        """The controller's design parameters."""
        return self.params if self.params is not None else Params.lab_rig()

    def resolved_plant_params(self) -> Params:
        """The plant's parameters (``ParameterError`` if the overrides are invalid)."""
        design = self.design_params()
        if self.plant_params is None:
            return design
        if isinstance(self.plant_params, Params):
            return self.plant_params
        return design.replace(**dict(self.plant_params))

    def trajectory(self) -> Trajectory:
        """The trajectory of this case."""
        if isinstance(self.scenario, Trajectory):
            return self.scenario
        try:
            make = SCENARIOS[self.scenario]
        except KeyError:
            raise ValueError(
                f"case {self.case_id}: unknown scenario {self.scenario!r}; "
                f"expected one of {', '.join(SCENARIOS)} or a Trajectory"
            ) from None
        return make(self.design_params())

    def scenario_name(self) -> str:
        """The scenario's name, or ``trajectory:`` and a hash of a given trajectory."""
        if isinstance(self.scenario, Trajectory):
            digest = hashlib.sha256(self.scenario.to_csv_string().encode()).hexdigest()
            return f"trajectory:{digest[:12]}"
        return self.scenario


def _check_seeds(seeds: Iterable[int] | int) -> list[int]:
    out = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
    if not out:
        raise ValueError("seeds: give at least one seed")
    for s in out:
        if not isinstance(s, int) or isinstance(s, bool) or s < 0:
            raise ValueError(f"seeds: {s!r} is not a non-negative int")
    return out


def _check_param_name(what: str, name: str) -> None:
    if name not in Params.names():
        raise ValueError(
            f"{what}: unknown parameter {name!r}; expected one of {', '.join(Params.names())}"
        )


def scaled_params(nominal: Params, what: str, factors: Mapping[str, float]) -> Params:
    """``nominal`` with each named parameter multiplied by its factor."""
    values = nominal.to_dict()
    try:
        return nominal.replace(**{k: f * values[k] for k, f in factors.items()})
    except ValueError as e:
        raise ValueError(f"{what}: factors {dict(factors)} give invalid parameters: {e}") from e


@dataclass(frozen=True)
class CaseTemplate:
    """What every case of a box, a grid or a study's point shares.

    ``design`` maps the plant's parameters at a point to the controller's design
    parameters there (default: always ``params``, or ``nominal`` if that is None).
    """

    nominal: Params
    params: Params | None
    controller: ControllerConfig | None
    plant: PlantConfig | None
    scenario: str | Trajectory
    seeds: list[int]
    design: Callable[[Params], Params] | None = None

    def cases(
        self,
        points: Iterable[tuple[Mapping[str, float], Mapping[str, Any]]],
        start: int = 0,
    ) -> list[Case]:
        """One case per point and seed, numbered from ``start``; a point is
        (parameter factors, settings changes)."""
        controller = self.controller if self.controller is not None else ControllerConfig()
        plant = self.plant if self.plant is not None else PlantConfig()
        fixed = self.params if self.params is not None else self.nominal
        out: list[Case] = []
        for factors, settings in points:
            ctrl = dataclasses.replace(controller, **settings.get("controller", {}))
            pl = dataclasses.replace(plant, **settings.get("plant", {}))
            plant_params = scaled_params(self.nominal, "point", factors)
            design = self.design(plant_params) if self.design is not None else fixed
            for seed in self.seeds:
                out.append(
                    Case(
                        case_id=start + len(out),
                        controller=ctrl,
                        plant=pl,
                        params=design,
                        plant_params=plant_params,
                        scenario=self.scenario,
                        seed=seed,
                        factors=dict(factors),
                    )
                )
        return out


def box(
    nominal: Params,
    ranges: Mapping[str, tuple[float, float]],
    *,
    corners: bool = True,
    samples: int = 0,
    seed: int = 0,
    seeds: Iterable[int] | int = (0,),
    params: Params | None = None,
    controller: ControllerConfig | None = None,
    plant: PlantConfig | None = None,
    scenario: str | Trajectory = "paper",
) -> list[Case]:
    """The cases of a box of plant parameters around ``nominal``.

    ``ranges`` maps parameter names to ``(low, high)`` factors of the nominal
    value. The points are the ``2**len(ranges)`` corners (if ``corners``; in
    ``itertools.product`` order, low before high), then ``samples`` points
    drawn uniformly in the box (``numpy.random.default_rng(seed)``). Each point
    runs once per noise seed in ``seeds`` (an int n means ``range(n)``).
    ``params`` are the controller's design parameters (default ``nominal``);
    ``controller``, ``plant`` and ``scenario`` apply to every case.
    """
    if not ranges:
        raise ValueError("ranges: give at least one parameter")
    bounds: dict[str, tuple[float, float]] = {}
    for name, r in ranges.items():
        _check_param_name("ranges", name)
        try:
            lo, hi = (float(v) for v in r)
        except (TypeError, ValueError):
            raise ValueError(
                f"ranges[{name!r}] = {r!r}: expected (low, high) factors of the nominal value"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
            raise ValueError(
                f"ranges[{name!r}] = {r!r}: expected finite factors with 0 < low <= high"
            )
        for f in (lo, hi):
            scaled_params(nominal, f"ranges[{name!r}]", {name: f})
        bounds[name] = (lo, hi)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise ValueError(f"samples = {samples!r}: expected a non-negative int")
    if not corners and samples == 0:
        raise ValueError("samples = 0 with corners = False gives no cases")
    names = list(bounds)
    points: list[dict[str, float]] = []
    if corners:
        points += [dict(zip(names, c, strict=True)) for c in itertools.product(*bounds.values())]
    if samples:
        rng = np.random.default_rng(seed)
        low = np.array([bounds[n][0] for n in names])
        high = np.array([bounds[n][1] for n in names])
        draws = rng.uniform(low, high, size=(samples, len(names)))
        points += [{n: float(v) for n, v in zip(names, row, strict=True)} for row in draws]
    common = CaseTemplate(nominal, params, controller, plant, scenario, _check_seeds(seeds))
    return common.cases((p, {}) for p in points)


def _settings_key(key: str) -> tuple[str, str] | None:
    """``("controller", field)`` for ``"controller.field"`` (likewise plant), else None."""
    section, _, name = key.partition(".")
    if not name or section not in ("controller", "plant"):
        return None
    cls = ControllerConfig if section == "controller" else PlantConfig
    fields = [f.name for f in dataclasses.fields(cls)]
    if name not in fields:
        raise ValueError(f"grid: unknown setting {key!r}; expected {section}.<{'|'.join(fields)}>")
    return section, name


def grid(
    nominal: Params,
    values: Mapping[str, Sequence[Any]],
    *,
    seeds: Iterable[int] | int = (0,),
    params: Params | None = None,
    controller: ControllerConfig | None = None,
    plant: PlantConfig | None = None,
    scenario: str | Trajectory = "paper",
) -> list[Case]:
    """The cases of a full factorial grid.

    ``values`` maps a parameter name to the factors of its nominal value to
    run, or ``"controller.<field>"`` / ``"plant.<field>"`` to the setting
    values to run (e.g. ``{"m_K": [0.8, 1.0, 1.25], "controller.horizon": [35,
    50]}``). Points are in ``itertools.product`` order; each runs once per seed.
    The other arguments are those of :func:`box`.
    """
    if not values:
        raise ValueError("values: give at least one parameter or setting")
    axes: list[tuple[str, tuple[str, str] | None, list[Any]]] = []
    for key, vals in values.items():
        target = _settings_key(key)
        if target is None:
            _check_param_name("values", key)
        vs = list(vals) if isinstance(vals, Sequence) and not isinstance(vals, str) else None
        if not vs:
            raise ValueError(f"values[{key!r}] = {vals!r}: expected a non-empty list")
        if target is None:
            for f in vs:
                if isinstance(f, bool) or not isinstance(f, (int, float)) or not f > 0:
                    raise ValueError(f"values[{key!r}]: factor {f!r} is not a positive number")
                scaled_params(nominal, f"values[{key!r}]", {key: float(f)})
        axes.append((key, target, vs))
    points = []
    for combo in itertools.product(*(a[2] for a in axes)):
        factors: dict[str, float] = {}
        settings: dict[str, dict[str, Any]] = {"controller": {}, "plant": {}}
        for (key, target, _), v in zip(axes, combo, strict=True):
            if target is None:
                factors[key] = float(v)
            else:
                settings[target[0]][target[1]] = tuple(v) if isinstance(v, list) else v
        points.append((factors, settings))
    common = CaseTemplate(nominal, params, controller, plant, scenario, _check_seeds(seeds))
    return common.cases(points)
