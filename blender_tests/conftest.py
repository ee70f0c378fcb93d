"""Put the repository root on sys.path so tests import ``fibercloth_addon`` from the tree,
and scripts/ for the development tools the tests drive (the reference renderer)."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
for folder in (ROOT, ROOT / "scripts"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
