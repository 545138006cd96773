"""``python -m uav_fdi.cli``: the same as the ``uav-fdi`` command."""

import sys

from uav_fdi.cli.main import main

sys.exit(main())
