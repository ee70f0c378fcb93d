"""How far a volume's look can follow its fibers: the look fit's flat patch
(``look_fit.fit_patch``) as fiber curves and as its volume, seen in the fit's two views
and in views it never saw, including the two on a warp's or a weft's specular cone.

    python scripts/bench_look_views.py [--presets silk_thread_orange,cotton_twill_blue]
        [--levels 2,4] [--output out/bench_look_views.json]

Per preset and view (camera elevation and azimuth from the warp, sun elevation and
azimuth, deg; the fit's sun, grey sky, orthographic camera, resolution and samples):
the fibers', the fitted volume's and the table volume's mean linear RGB and CIEDE2000
against the fibers, and the luminance of the volume at each g of the look fit's phase grid (fitted
albedo), of which the one closest to the fibers' luminance per view is reported: a
phase of the scattering angle alone cannot tell a view on a fiber's specular cone
(light and camera at opposite angles to the fiber) from one off it, so no g brings
such a view up to its fibers.

Per preset and each of ``--levels`` (volume levels a garment shows farther away): the
look fitted at that level and level 0's look, each on that level's patch volume,
against the fibers in every view - what fitting each level, rather than carrying level
0's look to it, buys.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber.colour import rgb_delta_e
from fibercloth_addon.core.presets.library import preset_files, resolve_preset
from fibercloth_addon.core.volume.volume_look import LUMINANCE, PHASE_GRID
from fibercloth_dev import cli_contract as cli

# (camera elevation, azimuth, sun elevation, azimuth) in deg, azimuth from the warp.
UNSEEN_VIEWS = {
    "front, on the weft's cone": (50.0, -35.0, 50.0, 30.0),  # light_scene's sun, setup_render
    "low sun behind": (50.0, -35.0, 20.0, 210.0),
    "on the warp's cone": (50.0, 55.0, 50.0, 120.0),
    "camera overhead": (80.0, 0.0, 30.0, 0.0),
    "low camera, high sun": (30.0, 90.0, 60.0, 270.0),
}


def named_views() -> tuple[list[str], tuple]:
    """The fit's views and the unseen ones: their names and (camera, sun) angles."""
    from fibercloth_addon.blender import look_fit

    names = [f"fit view {k + 1}" for k in range(len(look_fit.FIT_VIEWS))] + list(UNSEEN_VIEWS)
    return names, tuple(look_fit.FIT_VIEWS) + tuple(UNSEEN_VIEWS.values())


def measure(preset_name: str, levels: list[int]) -> dict:
    """Fibers, fitted and table volumes of one preset's fit patch in every view, and
    per level of ``levels`` its own look and level 0's (``measure_level``)."""
    from fibercloth_addon.blender import look_fit
    from fibercloth_addon.blender.materials import volume_scattering_for
    from fibercloth_addon.core.optics.phase import Phase

    preset = resolve_preset(preset_name)
    cloth = look_fit.look_cloth(preset)
    look = look_fit.fitted_volume_look(preset, cloth)
    table_albedo, table_phase = volume_scattering_for(preset)
    names, views = named_views()
    with look_fit.fit_patch(preset, cloth) as patch:
        fibers = patch.fiber_rgb(views)
        fitted = patch.volume_rgb(look.albedo, Phase("hg", look.g), views)
        table = patch.volume_rgb(table_albedo, table_phase, views)
        per_g = np.array(
            [patch.volume_rgb(look.albedo, Phase("hg", g), views) @ LUMINANCE for g in PHASE_GRID]
        )
    luminance = fibers @ LUMINANCE
    closest = np.argmin(np.abs(np.log(per_g / luminance)), axis=0)
    rows = [
        {
            "view": name,
            "camera_sun_deg": list(view),
            "fibers_rgb": fibers[k].tolist(),
            "fitted_rgb": fitted[k].tolist(),
            "fitted_de2000": float(rgb_delta_e(fitted[k], fibers[k])),
            "table_de2000": float(rgb_delta_e(table[k], fibers[k])),
            "fitted_luminance_ratio": float(fitted[k] @ LUMINANCE / luminance[k]),
            "closest_hg_g": PHASE_GRID[closest[k]],
            "closest_hg_luminance_ratio": float(per_g[closest[k], k] / luminance[k]),
        }
        for k, (name, view) in enumerate(zip(names, views, strict=True))
    ]
    return {
        "preset": preset_name,
        "fitted_albedo": list(look.albedo),
        "fitted_g": look.g,
        "fibers_luminance_spread": float(luminance.max() / luminance.min()),
        "views": rows,
        "levels": [measure_level(preset, cloth, look, level) for level in levels],
    }


def measure_level(preset, cloth, finest, level: int) -> dict:
    """On volume ``level``'s patch: CIEDE2000 per view against the fibers of the look
    fitted at that level and of level 0's look (``finest``)."""
    from fibercloth_addon.blender import look_fit
    from fibercloth_addon.core.optics.phase import Phase

    own = look_fit.fitted_volume_look(preset, cloth, level=level)
    _, views = named_views()
    with look_fit.fit_patch(preset, cloth, level=level) as patch:
        fibers = patch.fiber_rgb(views)
        fitted = patch.volume_rgb(own.albedo, Phase("hg", own.g), views)
        carried = patch.volume_rgb(finest.albedo, Phase("hg", finest.g), views)
    return {
        "level": level,
        "fitted_albedo": list(own.albedo),
        "fitted_g": own.g,
        "own_look_de2000": rgb_delta_e(fitted, fibers).tolist(),
        "level0_look_de2000": rgb_delta_e(carried, fibers).tolist(),
    }


def main() -> dict:
    parser = cli.ScriptParser(prog="bench_look_views.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--presets",
        type=cli.name_list(sorted(preset_files())),
        default=["silk_thread_orange", "cotton_twill_blue"],
    )
    parser.add_argument("--levels", type=cli.int_list(1, 8), default=[2, 4])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_look_views.json")
    args = parser.parse_args()
    import bpy

    import fibercloth_addon

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    try:
        results = [measure(name, args.levels) for name in args.presets]
    finally:
        fibercloth_addon.unregister()
    for result in results:
        print(
            f"{result['preset']}: fitted albedo "
            + ", ".join(f"{a:.3f}" for a in result["fitted_albedo"])
            + f", g {result['fitted_g']:.2f}; fibers' luminance spread over the views "
            f"{result['fibers_luminance_spread']:.2f}x"
        )
        for row in result["views"]:
            print(
                f"  {row['view']:26s} {row['camera_sun_deg']}: fitted dE00 "
                f"{row['fitted_de2000']:5.2f} (luminance x{row['fitted_luminance_ratio']:.2f}), "
                f"table {row['table_de2000']:5.2f}; closest HG g {row['closest_hg_g']:.2f} "
                f"x{row['closest_hg_luminance_ratio']:.2f}"
            )
        for row in result["levels"]:
            own, carried = row["own_look_de2000"], row["level0_look_de2000"]
            print(
                f"  level {row['level']}: its own look dE00 median {np.median(own):.2f} "
                f"(max {max(own):.2f}), level 0's look {np.median(carried):.2f} "
                f"(max {max(carried):.2f})"
            )
    output = {"machine": cli.machine_facts(), "presets": results}
    write_json(args.output, output)
    print(f"wrote {args.output}")
    return output


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
