"""What the reference renderer draws (``ReferenceScene``: curves, tables, camera, sun,
world), its files, and rendering scenes in a separate process."""

from __future__ import annotations

import sys
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from fibercloth_addon.core.base.errors import WorkError

from .table_bcsdf import TableBCSDF

ENTRY_POINT = Path(__file__).resolve().parents[2] / "scripts" / "reference_renderer.py"


@dataclass
class ReferenceScene:
    """What the reference renders, in metres: curve control points (P, 3) and radii
    (P,), points per curve and each curve's index into ``tables``; a camera ('PERSP'
    with ``camera_size`` its field of view in rad across the larger image side, or
    'ORTHO' with it the view width in m) looking down its local -z with +y up; a sun
    (unit direction toward it, RGB irradiance on a surface facing it, angular radius
    in rad) and a uniform world of RGB radiance ``background``."""

    points: np.ndarray
    radius: np.ndarray
    curve_sizes: np.ndarray
    curve_table: np.ndarray
    tables: list
    camera_to_world: np.ndarray
    camera_type: str
    camera_size: float
    width: int
    height: int
    sun_direction: np.ndarray
    sun_irradiance: np.ndarray
    sun_angle: float
    background: np.ndarray
    curve_basis: str = "catmull_rom"
    samples: int = 64
    max_depth: int = 64
    seed: int = 0

    def save(self, path: "str | Path") -> Path:
        """Write the scene to an .npz (tables flattened by index)."""
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "tables"}
        for k, table in enumerate(self.tables):
            for f in fields(TableBCSDF):
                arrays[f"table{k}_{f.name}"] = getattr(table, f.name)
        arrays["table_count"] = len(self.tables)
        np.savez(path, **arrays)
        return Path(path)

    @classmethod
    def load(cls, path: "str | Path") -> "ReferenceScene":
        with np.load(path) as data:
            tables = [
                TableBCSDF(
                    data[f"table{k}_sin_theta_i"],
                    data[f"table{k}_values"],
                    bool(data[f"table{k}_z_symmetric"]),
                    float(data[f"table{k}_width"]),
                )
                for k in range(int(data["table_count"]))
            ]
            named = {f.name: data[f.name] for f in fields(cls) if f.name != "tables"}
        for key in ("camera_type", "curve_basis"):
            named[key] = str(named[key])
        for key in ("width", "height", "samples", "max_depth", "seed"):
            named[key] = int(named[key])
        for key in ("camera_size", "sun_angle"):
            named[key] = float(named[key])
        return cls(tables=tables, **named)


def catmull_rom_polylines(
    points: np.ndarray, radius: np.ndarray, sizes: np.ndarray, subdivisions: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform Catmull-Rom curves through the control points (end points repeated, as
    Cycles does), each segment cut into ``subdivisions`` straight pieces; radius
    linear along each segment. Returns points, radii and sizes of the polylines."""
    out_p, out_r, out_n = [], [], []
    s = np.arange(subdivisions) / subdivisions
    basis = 0.5 * np.stack(
        [-(s**3) + 2 * s**2 - s, 3 * s**3 - 5 * s**2 + 2, -3 * s**3 + 4 * s**2 + s, s**3 - s**2],
        axis=1,
    )
    start = 0
    for size in sizes:
        p = points[start : start + size]
        r = radius[start : start + size]
        start += size
        padded = np.concatenate([p[:1], p, p[-1:]])
        windows = np.stack([padded[k : k + size - 1] for k in range(4)], axis=1)  # (seg, 4, 3)
        pieces = np.einsum("sk,gkc->gsc", basis, windows).reshape(-1, 3)
        rad = (r[:-1, None] * (1 - s) + r[1:, None] * s).reshape(-1)
        out_p.append(np.concatenate([pieces, p[-1:]]))
        out_r.append(np.concatenate([rad, r[-1:]]))
        out_n.append(len(out_p[-1]))
    return np.concatenate(out_p), np.concatenate(out_r), np.array(out_n)


def result_path(scene_path: Path) -> Path:
    """Where the CLI writes a scene's result: beside it, ``NAME.reference.npz``."""
    return scene_path.with_name(scene_path.name.removesuffix(".npz") + ".reference.npz")


def same_scene(a: ReferenceScene, b: ReferenceScene) -> bool:
    """Whether two scenes hold the same values (tables included)."""
    for f in fields(ReferenceScene):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "tables":
            if len(x) != len(y) or not all(
                np.array_equal(getattr(p, g.name), getattr(q, g.name))
                for p, q in zip(x, y, strict=True)
                for g in fields(TableBCSDF)
            ):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def render_in_subprocess(
    scenes: "list[ReferenceScene]", folder: Path, reuse: bool = False
) -> list[dict]:
    """Render ``scenes`` (each with its own samples, depth and seed) in one separate
    Python process (one Mitsuba start; no LLVM beside Blender's in the caller) and
    return each one's {'mean', 'stderr', 'coverage'}. With ``reuse``, a scene whose
    file in ``folder`` holds the same values and has a result is not rendered again."""
    import subprocess

    folder.mkdir(parents=True, exist_ok=True)
    paths, todo = [], []
    for k, scene in enumerate(scenes):
        path = folder / f"scene{k}.npz"
        kept = reuse and path.exists() and result_path(path).exists()
        if not (kept and same_scene(ReferenceScene.load(path), scene)):
            scene.save(path)
            todo.append(path)
        paths.append(path)
    done = (
        subprocess.run(
            [sys.executable, str(ENTRY_POINT), *map(str, todo)], capture_output=True, text=True
        )
        if todo
        else subprocess.CompletedProcess([], 0, "", "")
    )
    if done.returncode != 0:
        raise WorkError(f"the reference renderer failed: {done.stderr.strip()[-2000:]}")
    results = []
    for path in paths:
        with np.load(result_path(path)) as data:
            results.append({k: data[k] for k in ("mean", "stderr", "coverage")})
    return results
