"""Compatibility: grid parsing lives in :mod:`quadattitude.harness.grid`."""

from .harness.grid import check_scales, parse_gain_pair, parse_inertia_scales, parse_initial, parse_numbers, parse_set

__all__ = ["parse_numbers", "parse_inertia_scales", "parse_initial", "parse_gain_pair", "parse_set", "check_scales"]
