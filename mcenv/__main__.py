"""``python -m mcenv`` is the ``mcenv`` command."""

from mcenv.cli import main

raise SystemExit(main())
