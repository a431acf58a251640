"""Where the tests find the repository and their reference data, wherever under test/ they live."""
from __future__ import annotations

from pathlib import Path

TEST_ROOT = Path(__file__).resolve().parent
REPO = TEST_ROOT.parent
DATA = TEST_ROOT / "data"
