"""``python -m adpkit`` runs the command-line program."""

import sys

from adpkit.cli import main

sys.exit(main())
