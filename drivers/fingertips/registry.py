"""Fingertip types, registered by name: everything that differs between a BioTac SP, a WTS-FT
and whatever comes next, in one place.

A ``FingertipType`` bundles the frame layout, the contact channels, whether eq. 1's low-pass
filter runs, the heat-map layout, the study's published figures and where its simulation model
and hardware driver live. The rest of the code asks ``fingertip_type(name)`` and never compares
names. The sim model and the driver are named as ``"module:attribute"`` and imported only when
a run needs them, so that a stub test never imports MuJoCo and a sim run never the serial stack.

Adding a fingertip: one module that calls ``register`` (imported by ``drivers.fingertips``, or
by the test that uses it) and its YAML profile under ``fingertips:``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from pydantic import AfterValidator
from pydantic_core import PydanticCustomError

from drivers.errors import DriverError


@dataclass(frozen=True)
class Channel:
    """One contact channel a task profile may name: the frame words it reads, and their
    sensor names in the detector's activations (and the recording's tables)."""

    slots: tuple[int, ...]
    sensors: tuple[str, ...]


@dataclass(frozen=True)
class HeatMap:
    """How the recording's plots draw one fingertip: a grid image or dots at positions."""

    sensors: tuple[str, ...]
    """The activations drawn, in order."""
    grid: tuple[int, int] | None = None
    """(rows, columns) of a row-major image; None: dots at ``points_mm``."""
    points_mm: np.ndarray | None = None
    outline_mm: tuple[float, float, float, float] | None = None
    """Centre x, centre y, width and height of the ellipse drawn behind the dots (mm)."""
    raw_words: tuple[str, ...] = ()
    """Frame columns to draw (as a fraction of 4095) when the activations were not recorded."""


@dataclass(frozen=True)
class StudyFigures:
    """What the study (docs/study.md) published for this fingertip, for the experiment reports."""

    colour: str
    touch_mm: float
    """Deformation at first touch detection (mm)."""
    max_mass_g: Mapping[str, float]
    """Per object: the heaviest mass still held through the shake (g)."""
    slip_shape: str


@dataclass(frozen=True)
class FingertipType:
    name: str
    label: str
    """How messages name the device ("BioTac SP")."""
    frame_words: tuple[str, ...]
    """Column names of a raw frame's words, in the device's order."""
    layout: str
    """The frame layout in words, for the recording's metadata."""
    frame_rate_hz: float
    channels: Mapping[str, Channel]
    filtered: bool
    """Eq. 1's low-pass filter runs on the counted sensors (the profile must give its ``p``);
    otherwise the activation is the newest frame's counts."""
    heatmap: HeatMap
    stub_frame: Callable[[bool], np.ndarray]
    """The stub rig's frame at rest (False) or pressed (True)."""
    sim: str | None = None
    """``"module:attribute"`` of the simulation model (``drivers.sim.tips.SimTip``), or None."""
    hardware_section: str | None = None
    """The ``hardware:`` key that says where the devices are."""
    hardware: str | None = None
    """``"module:function"`` opening the three fingertips from that section and a clock."""
    study: StudyFigures | None = None

    def slots(self, channels: Sequence[str]) -> np.ndarray:
        """Indices into a frame of the sensors the named channels count, in order."""
        return np.array([s for ch in channels for s in self.channels[ch].slots], dtype=np.intp)

    def sensor_names(self, channels: Sequence[str]) -> list[str]:
        """Names of the counted sensors, in the detector's activation order."""
        return [n for ch in channels for n in self.channels[ch].sensors]

    def sim_model(self) -> Any:
        if self.sim is None:
            raise DriverError(f"the {self.label} ({self.name}) has no simulation model")
        return _resolve(self.sim, f"the {self.label} simulation model")

    def open_hardware(self, section: Any, clock: Any) -> Any:
        if self.hardware is None:
            raise DriverError(f"the {self.label} ({self.name}) has no hardware driver")
        return _resolve(self.hardware, f"the {self.label} driver")(section, clock)


_TYPES: dict[str, FingertipType] = {}


def register(tip: FingertipType) -> FingertipType:
    """Add a fingertip type; a second type under the same name is a mistake."""
    if tip.name in _TYPES and _TYPES[tip.name] is not tip:
        raise ValueError(f"a fingertip type {tip.name!r} is already registered")
    _TYPES[tip.name] = tip
    return tip


@contextmanager
def registered(tip: FingertipType) -> Iterator[FingertipType]:
    """``tip`` registered for the duration of a block (tests' own fingertip types)."""
    register(tip)
    try:
        yield tip
    finally:
        _TYPES.pop(tip.name, None)


def fingertip_names() -> list[str]:
    return sorted(_TYPES)


def study_fingertips() -> tuple[str, ...]:
    """The fingertips the study compared (those with published figures)."""
    return tuple(n for n in fingertip_names() if _TYPES[n].study is not None)


def find_fingertip(name: str) -> FingertipType | None:
    return _TYPES.get(name)


def fingertip_type(name: str) -> FingertipType:
    try:
        return _TYPES[name]
    except KeyError:
        raise DriverError(f"unknown fingertip {name!r}; known: {', '.join(fingertip_names())}") from None


def _known(name: str) -> str:
    if name not in _TYPES:
        raise PydanticCustomError("fingertip", "Input should be {known}",
                                  {"known": " or ".join(repr(n) for n in fingertip_names())})
    return name


class _NamesSchema:
    """The JSON Schema of a name: the names registered when the schema is written (editor completion)."""

    def __init__(self, names: Callable[[], list[str]]) -> None:
        self._names = names

    def __get_pydantic_json_schema__(self, core_schema: Any, handler: Any) -> dict[str, Any]:
        return {"type": "string", "enum": self._names()}


FingertipName = Annotated[str, AfterValidator(_known), _NamesSchema(fingertip_names)]
"""A registered fingertip type's name, as task files give it."""

ChannelName = Annotated[str, _NamesSchema(lambda: sorted({c for t in _TYPES.values() for c in t.channels}))]
"""A contact channel of some fingertip type (which type's, the task loader checks against the task)."""


def _resolve(target: str, what: str) -> Any:
    module_name, _, attr = target.partition(":")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except ModuleNotFoundError as exc:
        raise DriverError(f"{what} ({module_name}) is not available in this build: {exc}") from exc
