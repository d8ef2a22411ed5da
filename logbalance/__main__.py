"""``python -m logbalance``: the same as the ``logbalance`` command."""

from logbalance.cli import main

raise SystemExit(main())
