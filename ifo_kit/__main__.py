"""``python -m ifo_kit COMMAND ...``: the command line, :mod:`ifo_kit.cli`."""

import sys

from ifo_kit.cli import main

if __name__ == "__main__":
    sys.exit(main())
