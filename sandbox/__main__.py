"""``python -m sandbox`` is the ``laneless`` command."""

from sandbox.cli import main

raise SystemExit(main())
