"""The simulation side of each fingertip type (``FingertipType.sim`` names these objects).

Each has ``frame_s`` (the frame period) and ``with_slip`` (the model needs the contacts' slip
speeds, a pass over the friction rows); ``config`` picks its settings from ``sim.fingertips``,
``model`` builds one finger's sensor model, ``frame`` gives one frame from one skin's contacts,
``skin_geom`` the skin's MJCF geom in the skin body's frame and ``skin_centre_x`` where along the
finger (m, from the tip body) the skin's centre is.
"""

from __future__ import annotations

import numpy as np

from drivers.sim import biotac, wts
from drivers.sim.config import SimBiotac, SimFingertips, SimWts
from drivers.sim.skin import SkinContacts
from drivers.sim.world import _SKIN, _attrs, _vec


class BiotacTip:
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


class WtsTip:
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
