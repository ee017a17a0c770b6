"""``python -m vidreward`` = the ``vidreward`` command."""

import sys

from vidreward.pipeline.cli import main

sys.exit(main())
