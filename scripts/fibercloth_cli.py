"""FiberCloth headless command line: bake, build and render.

    blender --background --python-exit-code 3 --python scripts/fibercloth_cli.py -- COMMAND ...
    python scripts/fibercloth_cli.py COMMAND ...                    (the bpy module)

    bake    --fiber silk --dye disperse_orange_3 --dos 1 [--cross-section ...] [--quality draft]
    build   --preset silk_thread_orange --output shot/scene.blend [--representation volume]
            [--input layout.blend --curves Curve Curve.001]     (yarn along those curves)
    render  --input shot/scene.blend --output shot/frame.png [--samples 32] [--resolution 320]
            [--frame 1]     or   render --preset NAME --output frame.png

Every command prints a progress bar on stderr and, with --json, one JSON line of
results and timings on stdout. Exit codes: 0 done, 2 bad arguments or input (the
message names the field), 3 the work failed (I/O, render), 130 interrupted.
``build`` writes a farm-ready .blend: materials and OSL are stored in it, volume VDBs
are written beside it in ``fibercloth_volumes/`` and referenced with ``//`` paths, so
``blender -b scene.blend -f N`` renders it without the add-on or its cache.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

EXIT_OK, EXIT_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130


class ProgressBar:
    """A one-line terminal progress bar on stderr: ``ProgressBar("bake")(0.5)``."""

    def __init__(self, label: str, width: int = 30) -> None:
        self.label, self.width, self.shown = label, width, -1

    def __call__(self, fraction: float) -> None:
        filled = int(round(max(0.0, min(1.0, fraction)) * self.width))
        if filled != self.shown:
            self.shown = filled
            sys.stderr.write(f"\r{self.label:8s} [{'#' * filled}{'.' * (self.width - filled)}] "
                             f"{100 * fraction:5.1f} %")
            if filled == self.width:
                sys.stderr.write("\n")
            sys.stderr.flush()


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fibercloth_cli.py", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON line of results on stdout")
    sub = parser.add_subparsers(dest="command", required=True)

    bake = sub.add_parser("bake", help="bake (or find cached) a fiber's scattering table and fit")
    bake.add_argument("--fiber", required=True)
    bake.add_argument("--dye", default=None, help="dye name; omit for undyed")
    bake.add_argument("--dos", type=float, default=1.0, help="depth of shade in %% (0.1-4)")
    bake.add_argument("--cross-section", default=None)
    bake.add_argument("--quality", default="draft", choices=("draft", "default", "high"))

    build = sub.add_parser("build", help="build a preset as a swatch or along curves, save a .blend")
    build.add_argument("--preset", required=True, help="bundled preset name or a .json path")
    build.add_argument("--output", type=Path, required=True, help=".blend to write")
    build.add_argument("--representation", choices=("curves", "volume", "auto"), default=None,
                       help="override the preset's representation")
    build.add_argument("--input", type=Path, default=None, help=".blend holding the curves to follow")
    build.add_argument("--curves", nargs="*", default=None, help="curve object names in --input")
    build.add_argument("--resolution", type=int, default=320)
    build.add_argument("--samples", type=int, default=32)
    build.add_argument("--render", type=Path, default=None, help="also render the built scene to this PNG")

    render = sub.add_parser("render", help="render a .blend (or a preset directly) to an image")
    render.add_argument("--input", type=Path, default=None)
    render.add_argument("--preset", default=None)
    render.add_argument("--output", type=Path, required=True)
    render.add_argument("--samples", type=int, default=None)
    render.add_argument("--resolution", type=int, default=None)
    render.add_argument("--frame", type=int, default=None)
    args = parser.parse_args(argv)
    if args.command == "render" and (args.input is None) == (args.preset is None):
        parser.error("render needs exactly one of --input or --preset")
    return args


def resolve_preset(name_or_path: str):
    from fibercloth_addon.core.presets import PresetError, load_preset, preset_files
    path = Path(name_or_path)
    if path.suffix == ".json":
        return load_preset(path)
    files = preset_files()
    if name_or_path not in files:
        raise PresetError(f"--preset: no bundled preset {name_or_path!r} (have {sorted(files)})")
    return load_preset(files[name_or_path])


def command_bake(args: argparse.Namespace) -> dict:
    from fibercloth_addon.core import fit
    from fibercloth_addon.core.fibers import get_fiber
    if not 0.1 <= args.dos <= 4.0:
        raise ValueError(f"--dos must be a depth of shade in [0.1, 4] %, got {args.dos:g}")
    start = time.perf_counter()
    table, result = fit.fit_fiber(get_fiber(args.fiber), args.dye, args.dos / 100.0, args.cross_section,
                                  args.quality, progress=ProgressBar("bake"))
    bake_s = time.perf_counter() - start - (0.0 if result.cache == "hit" else result.seconds)
    return {"command": "bake", "key": table.meta["key"], "bake_cache": table.meta["cache"],
            "bake_seconds": bake_s, "fit_cache": result.cache, "fit_seconds": result.seconds,
            "fit_error": result.error, "physical_error": result.default_error,
            "params": result.params.as_dict()}


def _blender():
    import bpy

    import fibercloth_addon
    return bpy, fibercloth_addon


def _build_scene(preset, representation: str, input_blend, curve_names, resolution: int, samples: int,
                 volume_dir: "Path | None") -> dict:
    """Build ``preset`` into the current (fresh or loaded) scene; returns a summary."""
    bpy, _ = _blender()
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.curves import polylines_from_curve_object
    progress = ProgressBar("build")
    timings = {}
    start = time.perf_counter()
    if curve_names:
        missing = [n for n in curve_names if bpy.data.objects.get(n) is None]
        if missing:
            raise ValueError(f"--curves: {missing} not in {input_blend}")
        objects = [api.generate_yarn(polylines_from_curve_object(bpy.data.objects[n]), preset.fiber_type,
                                     preset.dye, preset.depth_of_shade, preset.yarn, f"{n}_fibers",
                                     progress=progress, closure=preset.closure, quality=preset.quality,
                                     cross_section=preset.cross_section)
                   for n in curve_names]
        chosen = "curves"
    else:
        weave = api.swatch_weave(preset.fiber_type, preset.yarn, preset.warps, preset.wefts, preset.weave)
        chosen = representation
        if representation == "auto":
            chosen = api.choose_representation(preset.fiber_type, weave.centre_m())
        if chosen == "volume":
            objects = [api.build_swatch_volume(preset.fiber_type, preset.dye, preset.depth_of_shade,
                                               preset.yarn, weave, directory=str(volume_dir) if volume_dir else None,
                                               progress=progress)]
        else:
            objects = api.build_swatch(preset.fiber_type, preset.dye, preset.depth_of_shade, preset.yarn, weave,
                                       progress=progress, closure=preset.closure, quality=preset.quality,
                                       cross_section=preset.cross_section)
    timings["build_s"] = time.perf_counter() - start
    progress(1.0)
    if bpy.context.scene.camera is None:
        api.setup_render(objects, resolution=resolution, samples=samples)
    return {"representation": chosen, "objects": [o.name for o in objects], "timings": timings}


def command_build(args: argparse.Namespace) -> dict:
    bpy, addon = _blender()
    preset = resolve_preset(args.preset)
    output = args.output.resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    if args.input:
        bpy.ops.wm.open_mainfile(filepath=str(args.input.resolve()))
    else:
        bpy.ops.wm.read_factory_settings(use_empty=True)
    addon.register()
    bpy.ops.wm.save_as_mainfile(filepath=str(output))        # so paths beside it can be // relative
    summary = _build_scene(preset, args.representation or preset.representation, args.input, args.curves,
                           args.resolution, args.samples, output.parent / "fibercloth_volumes")
    bpy.ops.file.make_paths_relative()
    bpy.ops.wm.save_as_mainfile(filepath=str(output))
    if args.render:
        start = time.perf_counter()
        _render_to(args.render)
        summary["timings"]["render_s"] = time.perf_counter() - start
    addon.unregister()
    return {"command": "build", "preset": preset.name, "output": str(output), **summary}


def _render_to(path: Path) -> Path:
    from fibercloth_addon.blender import api
    output = path.resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    api.render_png(str(output))
    if not output.exists():
        raise RuntimeError(f"render wrote no image at {output}")
    return output


def command_render(args: argparse.Namespace) -> dict:
    bpy, addon = _blender()
    start = time.perf_counter()
    if args.input:
        if not args.input.exists():
            raise ValueError(f"--input: {args.input} does not exist")
        bpy.ops.wm.open_mainfile(filepath=str(args.input.resolve()))
        summary = {"input": str(args.input)}
    else:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        addon.register()
        preset = resolve_preset(args.preset)
        summary = _build_scene(preset, preset.representation, None, None, args.resolution or 320,
                               args.samples or 32, None)
    scene = bpy.context.scene
    if args.samples:
        scene.cycles.samples = args.samples
    if args.resolution:
        scene.render.resolution_x = scene.render.resolution_y = args.resolution
    if args.frame is not None:
        scene.frame_set(args.frame)
    load_s = time.perf_counter() - start
    start = time.perf_counter()
    output = _render_to(args.output)
    return {"command": "render", "output": str(output), **summary,
            "timings": {"load_s": load_s, "render_s": time.perf_counter() - start}}


def main(argv: "list[str] | None" = None) -> int:
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    try:
        args = parse_args(argv)
    except SystemExit as exit_:
        return int(exit_.code or 0) and EXIT_INPUT
    commands = {"bake": command_bake, "build": command_build, "render": command_render}
    try:
        start = time.perf_counter()
        result = commands[args.command](args)
        result["total_s"] = time.perf_counter() - start
    except KeyboardInterrupt:
        sys.stderr.write("\ninterrupted\n")
        return EXIT_INTERRUPTED
    except ValueError as error:                 # bad input, presets included
        sys.stderr.write(f"error: {error}\n")
        return EXIT_INPUT
    except (RuntimeError, OSError) as error:
        sys.stderr.write(f"failed: {error}\n")
        return EXIT_FAILED
    if args.json:
        print(json.dumps(result))
    else:
        sys.stderr.write(f"done: {json.dumps(result)}\n")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
