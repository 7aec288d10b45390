"""``python -m ngif_serve`` is ``ngif-serve``."""

from ngif_serve.cli import main

raise SystemExit(main())
