"""The rig's sensor settings of :class:`rackfeeder.Plant`: the Python mirror of the Rust
``rf_model::SensorConfig`` (defaults taken from Rust).

>>> import rackfeeder as rf
>>> quiet = rf.SensorConfig(noise=False, delay_steps=0)
>>> plant = rf.Plant(rf.Params.lab_rig(), sensors=quiet)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rackfeeder._rackfeeder import _settings_schema

_S: dict[str, Any] = _settings_schema()["sensors"]


@dataclass(frozen=True)
class ChannelNoise:
    """One sensor channel: ``sigma`` [m] the standard deviation of the additive Gaussian
    noise, ``quantum`` [m] the quantisation step (0 = none). No defaults (as in Rust):
    :class:`SensorConfig` holds the rig's values per channel."""

    sigma: float
    quantum: float


def _channel(name: str) -> Any:
    return field(default_factory=lambda: ChannelNoise(**_S[name]))


@dataclass(frozen=True)
class SensorConfig:
    """The rig's sensors: ``carriage`` (y_S, magnetostrictive transducer), ``cage`` (x_K,
    motor encoder), ``gauge`` (the foot strain gauges as the equivalent tip deflection of
    the first Ritz function); ``delay_steps`` [samples] the measurement delay; ``noise``
    the random noise on (the quantisation stays when off); ``seed`` of the noise.
    Defaults: the rig (positions sigma 5 um with 10 um steps, gauge sigma 20 um, delay 1).
    """

    carriage: ChannelNoise = _channel("carriage")
    cage: ChannelNoise = _channel("cage")
    gauge: ChannelNoise = _channel("gauge")
    delay_steps: int = _S["delay_steps"]
    noise: bool = _S["noise"]
    seed: int = _S["seed"]

    @classmethod
    def ideal(cls, delay_steps: int = 0, seed: int = 0) -> SensorConfig:
        """No noise, no quantisation."""
        none = ChannelNoise(sigma=0.0, quantum=0.0)
        return cls(none, none, none, delay_steps=delay_steps, noise=False, seed=seed)
