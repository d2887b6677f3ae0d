"""``python -m benchmark`` is the ``rcpo-bench`` command."""

import sys

from benchmark.cli import main

sys.exit(main())
