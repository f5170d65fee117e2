"""``python -m quadattitude.cli``."""

from . import main

raise SystemExit(main())
