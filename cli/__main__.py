"""``python -m logbalance``: the same as the ``logbalance`` command."""

from logbalance.main import main

raise SystemExit(main())
