"""``python3 -m clusterbake_client``: the command line (cli.main)."""

import sys

from .cli import main

sys.exit(main())
