"""The live page's tests use the coordinator tests' in-memory fake PX4 (tests/coordinator)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "coordinator"))
