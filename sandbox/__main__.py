"""``python -m sandbox`` is the ``laneless`` command."""

from .cli import main

raise SystemExit(main())
