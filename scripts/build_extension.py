"""Build and validate dist/fibercloth-<version>.zip (``fibercloth_dev.extension_zip``).

python scripts/build_extension.py [--output-dir dist]
"""

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_dev

from fibercloth_dev.extension_zip import build


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=Path, default=ROOT / "dist")
    args = parser.parse_args()
    start = time.perf_counter()
    target = build(args.output_dir)
    print(
        f"built and validated {target} ({target.stat().st_size / 1024:.1f} KiB) "
        f"in {time.perf_counter() - start:.2f} s"
    )


if __name__ == "__main__":
    main()
