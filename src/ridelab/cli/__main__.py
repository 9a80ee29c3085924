"""``python -m ridelab.cli``: the ``ridelab`` console script."""

import sys

from ridelab.cli import main

sys.exit(main())
