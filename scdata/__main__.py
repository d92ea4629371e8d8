"""``python -m scdata``: the ``scdata`` command line."""

import sys

from scdata.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
