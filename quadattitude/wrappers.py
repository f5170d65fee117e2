"""Compatibility: :class:`InputDelay` lives in :mod:`quadattitude.env.wrappers`."""

from .env.wrappers import InputDelay

__all__ = ["InputDelay"]
