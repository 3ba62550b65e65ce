"""``python -m sim_bridge`` runs the ``sim-bridge`` CLI."""

import sys

from sim_bridge.cli import main

sys.exit(main())
