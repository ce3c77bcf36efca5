"""``python -m clients.vr_bridge``: the same as ``tandem-vr-bridge``."""

import sys

from clients.vr_bridge.cli import main

sys.exit(main())
