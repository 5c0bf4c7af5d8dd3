"""`python -m muslin`: the same command line as the `muslin` script."""

import sys

from .cli import main

sys.exit(main())
