"""``python -m clients.controller_bridge``: the same as ``tandem-controller-bridge``."""

import sys

from clients.controller_bridge.cli import main

sys.exit(main())
