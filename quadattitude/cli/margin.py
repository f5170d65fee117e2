"""``quadattitude margin``: Lee's delay margin, robustness maps, Monte Carlo."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    from ..analysis.command import add_margin_parser

    return add_margin_parser(sub)


def run(a: argparse.Namespace) -> int:
    from ..analysis.command import cmd_margin

    return cmd_margin(a)
