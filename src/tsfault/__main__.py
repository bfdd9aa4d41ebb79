"""``python -m tsfault``."""

import sys

from tsfault.cli import main

sys.exit(main())
