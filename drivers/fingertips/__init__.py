"""Fingertip types as plug-ins (``registry``); importing the package registers the built-in ones."""

from drivers.fingertips import biotac_sp, wts_ft  # noqa: F401  (each registers itself)
from drivers.fingertips.registry import (
    Channel,
    ChannelName,
    FingertipName,
    FingertipType,
    HeatMap,
    StudyFigures,
    find_fingertip,
    fingertip_names,
    fingertip_type,
    register,
    registered,
    study_fingertips,
)

__all__ = ["Channel", "ChannelName", "FingertipName", "FingertipType", "HeatMap", "StudyFigures", "find_fingertip",
           "fingertip_names", "fingertip_type", "register", "registered", "study_fingertips"]
