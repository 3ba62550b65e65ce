"""The live page's tests use the coordinator tests' in-memory fake PX4 (tests/coordinator) and
the fly integration tests' helpers (tests/integration)."""

import sys
from pathlib import Path

TESTS = Path(__file__).parents[1]
sys.path.insert(0, str(TESTS / "coordinator"))
sys.path.insert(0, str(TESTS / "integration"))
