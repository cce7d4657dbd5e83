"""`python -m skilllang`: the same as the `skilllang` command."""

import sys

from skilllang.cli import main

sys.exit(main())
