"""Fingertip types as plug-ins (``registry``); importing the package registers the built-in ones."""

from drivers.fingertips import biotac_sp, wts_ft  # noqa: F401  (each registers itself)
