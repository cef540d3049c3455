"""Pick a backend by name: ``sim`` (default), ``hardware``, ``stub``, ``replay``.

Backends are imported lazily, so a task on the simulation never imports the
serial stack and a stub test never imports MuJoCo.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from drivers.base import FingertipKind, Rig
from drivers.errors import DriverError


@dataclass(frozen=True)
class RigSpec:
    """What a backend needs to build a rig for one run.

    ``document`` is the fully resolved, validated task file as plain data
    (library includes merged): backends read their own sections from it
    (``sim`` the object, materials and physics; ``hardware`` its ports), so
    that no driver imports the application's models.
    """

    backend: str
    fingertip: FingertipKind
    seed: int
    tick_s: float
    document: Mapping[str, Any]


RigFactory = Callable[[RigSpec], Rig]

_FACTORIES: dict[str, str | RigFactory] = {
    "sim": "drivers.sim.rig:open_rig",
    "hardware": "drivers.hardware.rig:open_rig",
}


def register_backend(name: str, factory: str | RigFactory) -> None:
    """Add a backend: a factory, or ``"module:function"`` to import on first use."""
    _FACTORIES[name] = factory


def backend_names() -> list[str]:
    return sorted(_FACTORIES)


def open_rig(spec: RigSpec) -> Rig:
    """Build the rig for ``spec.backend``; raises DriverError naming what is wrong."""
    try:
        factory = _FACTORIES[spec.backend]
    except KeyError:
        raise DriverError(
            f"unknown backend {spec.backend!r}; known: {', '.join(backend_names())}"
        ) from None
    if isinstance(factory, str):
        module_name, _, attr = factory.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            raise DriverError(
                f"backend {spec.backend!r} is not available: {exc} "
                "(is the package installed with its extras?)"
            ) from exc
        factory = getattr(module, attr)
        _FACTORIES[spec.backend] = factory
    return factory(spec)
