"""``python -m verify``."""

from verify.cli.app import main

raise SystemExit(main())
