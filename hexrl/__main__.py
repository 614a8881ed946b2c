"""`python -m hexrl` is the `hexrl` command."""

import sys

from hexrl.cli import main

sys.exit(main())
