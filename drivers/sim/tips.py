"""The simulation side of each fingertip type: its settings, sensor model and skin geom.

``drivers.fingertips`` names these objects (``FingertipType.sim``); the world, the fingertip
bench and the sponge experiment ask the type for them instead of comparing names.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from drivers.sim import biotac, wts
from drivers.sim.config import SimBiotac, SimFingertips, SimWts
from drivers.sim.skin import SkinContacts
from drivers.sim.world import _SKIN, _attrs, _vec


class SimTip:
    """One fingertip type's simulation: a sensor model per finger, frames at ``frame_s``."""

    frame_s: float
    with_slip: bool
    """Whether the model needs the slip speeds of the skin's contacts (they cost a pass over
    the friction rows)."""

    def config(self, tips: SimFingertips) -> Any:
        raise NotImplementedError

    def model(self, cfg: Any, rng: np.random.Generator) -> Any:
        raise NotImplementedError

    def frame(self, model: Any, contacts: SkinContacts) -> np.ndarray:
        """One frame of ``model`` from one skin's contacts."""
        raise NotImplementedError

    def skin_geom(self, finger: str, cfg: Any) -> str:
        """The skin's MJCF geom in the skin body's frame."""
        raise NotImplementedError

    def skin_centre_x(self, cfg: Any) -> float:
        """Where along the finger (m, from the tip body) the skin's centre is."""
        raise NotImplementedError


class BiotacTip(SimTip):
    frame_s = biotac.FRAME_S
    with_slip = True

    def config(self, tips: SimFingertips) -> SimBiotac:
        return tips.biotac_sp

    def model(self, cfg: SimBiotac, rng: np.random.Generator) -> biotac.BiotacModel:
        return biotac.BiotacModel(cfg, rng)

    def frame(self, model: biotac.BiotacModel, contacts: SkinContacts) -> np.ndarray:
        return model.frame(contacts, self.frame_s)

    def skin_geom(self, finger: str, cfg: SimBiotac) -> str:
        return (f'<geom name="{finger}_skin" type="ellipsoid" size="{_vec(biotac.SKIN_SEMI_AXES)}" '
                f'pos="{_vec(biotac.SKIN_CENTRE)}" rgba=".9 .75 .6 1" {_attrs(_SKIN)} condim="4"/>')

    def skin_centre_x(self, cfg: SimBiotac) -> float:
        return float(biotac.SKIN_CENTRE[0])


class WtsTip(SimTip):
    frame_s = wts.FRAME_S
    with_slip = False

    def config(self, tips: SimFingertips) -> SimWts:
        return tips.wts_ft

    def model(self, cfg: SimWts, rng: np.random.Generator) -> wts.WtsModel:
        return wts.WtsModel(cfg, rng)

    def frame(self, model: wts.WtsModel, contacts: SkinContacts) -> np.ndarray:
        return model.frame(contacts)

    def skin_geom(self, finger: str, cfg: SimWts) -> str:
        length, width, thick = (x / 1000.0 for x in cfg.size_mm)
        return (f'<geom name="{finger}_skin" type="box" size="{length / 2} {width / 2} {thick / 2}" '
                f'pos="{length / 2 - wts.INSET_X_M} 0 {thick / 2 - wts.INSET_Z_M}" rgba=".15 .15 .15 1" '
                f'{_attrs(_SKIN)} condim="4"/>')

    def skin_centre_x(self, cfg: SimWts) -> float:
        return cfg.size_mm[0] / 2000.0 - wts.INSET_X_M


BIOTAC = BiotacTip()
WTS = WtsTip()
