"""``python -m pipeline``: the ``rbcshear`` command line."""
from pipeline.cli import main

raise SystemExit(main())
