"""``python -m forcer``: the same as the ``forcer`` command."""

from forcer.cli import main

raise SystemExit(main())
