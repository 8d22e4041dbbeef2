"""``python -m verify``."""

from .cli import main

raise SystemExit(main())
