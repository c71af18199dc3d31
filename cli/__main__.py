"""``python -m torsionlab.cli``: the ``torsionlab`` command."""

import sys

from torsionlab.cli import main

if __name__ == "__main__":
    sys.exit(main())
