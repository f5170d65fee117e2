"""``python -m quadattitude.cli``."""

from . import run_command_line

raise SystemExit(run_command_line())
