"""``python -m ecotraj``: the same command line as the ``ecotraj`` script."""

import sys

from ecotraj.cli import main

sys.exit(main())
