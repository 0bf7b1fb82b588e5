"""`python -m mjcyl`: the `mjcyl` command, for an environment whose scripts folder is not on PATH."""

import sys

from mjcyl.cli import main

sys.exit(main())
