"""``python -m cnc_tools``: the ``cnc`` command (see ``cnc --help``)."""

import sys

from cnc_tools.cli.main import main

sys.exit(main())
