"""Compatibility: report tables live in :mod:`quadattitude.harness.report`."""

from .harness.report import SettlingTable, scale_label, settling_tables, tables_markdown

__all__ = ["SettlingTable", "settling_tables", "tables_markdown", "scale_label"]
