"""`python -m speer_launcher.cli` = `bin/speer`."""

import sys

from speer_launcher.cli import main

sys.exit(main())
