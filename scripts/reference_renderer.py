"""Render ReferenceScene files with the reference renderer (``fibercloth_dev.reference_renderer``):

python scripts/reference_renderer.py SCENE.npz [MORE.npz ...]   (-> SCENE.reference.npz)
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.storage import atomic_write_path
from fibercloth_dev.cli_contract import ScriptParser, exit_script, run_script
from fibercloth_dev.reference.render import render
from fibercloth_dev.reference.scene import ReferenceScene, result_path


def main() -> None:
    parser = ScriptParser(description="Path-trace ReferenceScene files with their baked tables.")
    parser.add_argument(
        "scenes",
        type=Path,
        nargs="+",
        help="ReferenceScene .npz files (each NAME.npz "
        "gets NAME.reference.npz beside it: mean, stderr, coverage)",
    )
    args = parser.parse_args()
    for path in args.scenes:
        scene = ReferenceScene.load(path)
        mean, stderr, coverage = render(scene, scene.samples, scene.max_depth, scene.seed)
        atomic_write_path(
            result_path(path),
            lambda tmp: np.savez(tmp, mean=mean, stderr=stderr, coverage=coverage),  # noqa: B023
        )
        print(f"{path.name}: mean {mean.reshape(-1, 3).mean(axis=0)}")


if __name__ == "__main__":
    exit_script(run_script(main))
