"""Benchmark JSON -> Markdown tables, so the documented figures are regenerated from what
the benchmarks wrote, never retyped (``scripts/bench_report.py`` writes
docs/benchmarks.md with it).

Every benchmark's JSON is read the same way: its ``machine`` facts become a line; each
list of records becomes a table (a column per scalar field, in first-seen order); a
record's own lists of records become tables under it, captioned by its scalar fields;
top-level scalars become a list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_FIGURES = 8  # a longer list of numbers is a curve: left to the JSON and the plots


@dataclass(frozen=True)
class Benchmark:
    """A benchmark the report knows: its JSON file, title and the command that writes it."""

    name: str
    title: str
    command: str
    about: str
    images: tuple[tuple[str, str], ...] = ()  # (file beside the JSON, what it shows)


BENCHMARKS = (
    Benchmark(
        "version_matrix",
        "The suite on each Blender line",
        "python scripts/version_matrix.py --versions 4.2.23,4.5.15 --tests blender_tests/blender "
        "--output docs/benchmarks/version_matrix.json",
        "The Blender tests on the bpy wheels of the LTS lines, as `make test-lts` runs them "
        "(`make test` runs the whole suite on 5.0.1; without `--tests`, the whole suite): "
        "passed, failed and skipped tests and the wall time of each.",
    ),
    Benchmark(
        "bench_tracer",
        "Tracer: throughput, and bake time against table error",
        "python scripts/bench_tracer.py --fibers polyester,silk "
        "--output docs/benchmarks/bench_tracer.json",
        "Path segments per second of the Monte-Carlo tracer (and of Mitsuba 3 tracing the "
        "same smooth fiber as a prism, alternated with it, where Mitsuba is installed), "
        "and each fiber's table error "
        "against a reference traced with 16x the largest budget, at the default quality's "
        "resolution (relative L1 on a subset of incidence nodes), as the budget grows.",
    ),
    Benchmark(
        "bench_fit",
        "Closure fit: error of the fitted Chiang closure against its table",
        "python scripts/bench_fit.py --output docs/benchmarks/bench_fit.json",
        "Per fiber and cross-section: bake and fit time, the fit's error and the physical "
        "default's against the same table.",
    ),
    Benchmark(
        "colour_table",
        "Dye colours",
        "python scripts/colour_table.py --output docs/benchmarks/colour_table.json",
        "CIEDE2000 between the RGB absorption model and the spectral truth, each dye at "
        "0.1 / 1 / 4 % depth of shade through n = 1, 3, 10, 30 mean chords (`chords`): "
        "RGB mu_a matched over one chord (`one_chord`) or over the paths light takes "
        "(`many_chords`, what FiberCloth uses), against the gamut floor no RGB renderer "
        "can beat; - where the truth is too dark to see. `mu_rgb_per_mm`: the RGB mu_a.",
    ),
    Benchmark(
        "bench_volume",
        "Structured volume: transmittance laws against explicit fibers",
        "python scripts/bench_volume.py --skip-render --output docs/benchmarks/bench_volume.json",
        "Gamma and Beer-Lambert transmittance against rays traced through the real fibers, "
        "with voxelization time and grid sizes.",
        (
            (
                "volume_transmittance.png",
                "transmittance against distance; rows: silk, polyester, cotton and wool "
                "yarns, columns: along x, y, z; white the real fibers (explicit rays), red "
                "Beer-Lambert on the voxel mean, green the gamma law",
            ),
        ),
    ),
    Benchmark(
        "bench_appearance",
        "Appearance: Cycles against the exact-table reference",
        "python scripts/bench_appearance.py --fibers silk,polyester,cotton,cotton_mercerized,"
        "wool --output docs/benchmarks/bench_appearance.json",
        "The bench's 5 x 5 twill of each fiber (draft table, 1 % dye where the preset has "
        "one, 96^2, front-lit) at the demo framing (zoom 1) and 4x closer, against the "
        "reference renderer shading every fiber with its baked table: mean-colour "
        "CIEDE2000, per-channel mean ratio, pixel RMS, render seconds and noise, for the "
        "fitted closure alone (reference renderer), the old closure (the Chiang lobes "
        "without the reflection lobe) and Cycles' curves and volumes.",
    ),
    Benchmark(
        "bench_appearance_time",
        "Appearance: render time to equal error, curves and volume",
        "python scripts/bench_appearance.py --fibers silk --samples 4,8,16,32,64 --variants "
        "'curves fitted' 'volume gamma' --reuse-references "
        "--output docs/benchmarks/bench_appearance_time.json",
        "The appearance bench's silk at the demo framing (where the automatic "
        "representation switches) and 4x closer, the fitted curves and the gamma volume at "
        "five sample counts: per case the least pixel RMS against the reference both reach "
        "and the seconds each takes to reach it (`time_to_error`).",
    ),
    Benchmark(
        "bench_geometry",
        "Geometry: yarn, swatch and knit build times and sizes",
        "python scripts/bench_geometry.py --output docs/benchmarks/bench_geometry.json",
        "Median build times over repeats, point counts and memory.",
    ),
    Benchmark(
        "bench_swatch_look",
        "Swatch path: one cloth as curves and as its volume",
        "python scripts/bench_swatch_look.py --presets silk_thread_orange,cotton_twill_blue "
        "--output docs/benchmarks/bench_swatch_look.json",
        "A 16 x 16 swatch (96^2, 32 spp) as fiber curves, as its volume with the fitted look "
        "(what `api.build` makes) and with the table's albedo and phase, front-lit "
        "(`light_scene`) and in a light no fit saw: mean sRGB of the frame's central half, "
        "CIEDE2000 of its mean linear colour against the curves', render seconds.",
    ),
    Benchmark(
        "bench_look_views",
        "Volume look: how far a fitted volume follows its fibers over views",
        "python scripts/bench_look_views.py --levels 2,4 "
        "--output docs/benchmarks/bench_look_views.json",
        "The look fit's flat patch as fibers and as its volume (fitted look, and the table's "
        "albedo and phase) in the fit's two views and five it never saw, two of them on a "
        "warp's or weft's specular cone, under the fit's sun and sky above: CIEDE2000 of the "
        "mean colour against the fibers and the fitted volume's luminance over the fibers'. "
        "Then on volume levels 2 and 4: CIEDE2000 per view of the look fitted at that level "
        "and of level 0's look, each on that level's patch volume.",
    ),
    Benchmark(
        "bench_garment",
        "Garment: build time and memory as the cloth grows",
        "python scripts/bench_garment.py --scales 1,4,8 --no-seam --render-views overview "
        "--output docs/benchmarks/bench_garment.json",
        "A wool twill 2/2 scarf (20 x 60 cm at 30 x 30 /cm of 30 tex, in soft folds) woven "
        "onto its mesh with level of detail, and the same at 16x and 64x its area (both "
        "sides 4x and 8x): seen whole (the camera pulled back as far) and from 4 cm off its "
        "middle (close-up, the rest of the cloth off screen as a shadow volume). Each case "
        "in its own process with its own empty cache (the closure fit, look fit and level "
        "matches paid in every build): build seconds, peak memory (RSS, the whole view x1 "
        "with its 512^2 render), fiber points and volume segments per level, VDB bytes.",
    ),
    Benchmark(
        "bench_garment_seam",
        "Garment: where the volume begins, at a grazing view",
        "python scripts/bench_garment.py --seam-only "
        "--output docs/benchmarks/bench_garment_seam.json",
        "The scarf's undyed wool on a 2 x 12 cm strip seen low along its length from 1.7 to "
        "13.5 cm (256^2, 8 spp): every fiber against level of detail with the default policy "
        "(curves while a yarn spacing spans a pixel, down to a fiber per ply) and with the "
        "last stop's (2 pixels, 3 fibers per ply: 'auto 2 px'). Mean-colour "
        "CIEDE2000 per band of image rows (top = far), the noise floor (every fiber at two "
        "seeds), each band's texture, tiles per level, fiber points, build and render seconds.",
        (("garment_seam.png", "every fiber | level of detail | level of detail, 2 px a yarn"),),
    ),
    Benchmark(
        "bench_animation",
        "Cloth that moves: fibers following an animated mesh",
        "python scripts/bench_animation.py --frames 24 --render --resolution 128 --samples 4 "
        "--output docs/benchmarks/bench_animation.json",
        "The scarf's close-up (bench_garment's scarf and camera, level of detail, at the "
        "render's resolution) built once, then swung by an animated shape key: per frame "
        "the seconds the depsgraph takes to move the fiber curves with the mesh (the follow "
        "modifier), the render seconds and the process's peak memory. Built without "
        "--shot, so its volume levels stay where they were built (the next section's shot "
        "voxelizes them per frame). It uses the cache as it finds it (this run: tables, "
        "fits and level VDBs already cached, so build_s is a warm build).",
    ),
    Benchmark(
        "bench_animation_drape",
        "Cloth that moves: a shot whose volumes follow",
        "python scripts/bench_animation.py --scene drape --frames 8 --shot --render "
        "--resolution 320 --samples 8 --output docs/benchmarks/bench_animation_drape.json",
        "The demo's silk hanging over its rail, seen whole, both sides swinging 15 degrees "
        "about the rail over 8 frames, built as a shot (detail planned over the frames, "
        "each volume level voxelized on every frame's mesh): a warm one-frame build, the "
        "shot's build and the volumes' seconds per extra frame; per frame the deformation "
        "and render seconds and the cloth's stretch against the scale it was woven at "
        "(spacing factors along U and V, the U-V angle: the rest mesh's own UV stretch "
        "included).",
    ),
    Benchmark(
        "bench_knit_density",
        "Knit densities against Munden's constants",
        "python scripts/bench_knit_density.py --output docs/benchmarks/bench_knit_density.json",
        "Plain wool jersey at the dry-relaxed densities Munden's constants give for a loop "
        "length (courses/cm = 5.0 / l, wales/cm = 3.8 / l) over tex 20-120 and tightness "
        "factors 1.2-1.6: whether FiberCloth's loop builds, the loop length it makes, its "
        "kc, kw and tightness factor and how far kc and kw are from Munden's; then 5 x 7 "
        "/cm of 60 and 90 tex.",
    ),
    Benchmark(
        "bench_knit_cover",
        "Knit cover at normal incidence",
        "python scripts/bench_knit_cover.py --output docs/benchmarks/bench_knit_cover.json",
        "Plain wool jersey at three gauges (a 6 x 6 stitch patch, rays on its central 2 x 2 "
        "stitches, stratified): the fraction of normal-incidence rays that pass every fiber "
        "(explicit ray-capsule tests, as the level match traces them) beside the cover the "
        "yarns give (rays within a yarn's section in projection: bulky where free, narrowed "
        "where pressed), the light that passes through the yarns themselves, and what the "
        "same sections would pass were their fibers laid at random (Poisson: the fibers' "
        "projected widths over the section's, by its chord).",
    ),
    Benchmark(
        "bench_renderer_split",
        "Cycles against the reference on one closure, by path depth and packing",
        "python scripts/bench_renderer_split.py --fibers polyester,silk,cotton "
        "--output docs/benchmarks/bench_renderer_split.json",
        "The appearance bench's swatch 4x closer (96^2), and in its place straight fibers "
        "in two layers, spaced (a fiber's width of gap) or packed (the second layer in "
        "the first's gaps), each shaded by its fitted closure in both renderers - the "
        "reference with the closure averaged over the fiber's width, Cycles at each hit's "
        "offset across it - at path depths 1 (direct light on the first fiber met), 2 and "
        "64: mean colour of each, their ratio and CIEDE2000, and what the orders a depth "
        "adds contribute (Cycles over the reference).",
    ),
    Benchmark(
        "bench_design",
        "Designed cloth: a check at the switch distance, and what a design costs",
        "python scripts/bench_design.py --samples 64 --output docs/benchmarks/bench_design.json",
        "The gingham preset (8-end blue and white checks) over a flat 7 x 7 cm sheet seen "
        "straight down from 1.1 and 1.5 times the distance where level of detail stops "
        "building curves (256^2, 64 spp): CIEDE2000 of each check's mean colour, every "
        "fiber against level of detail, by kind of check (warp look x weft look), beside "
        "the noise floor (every fiber, two seeds). Then the gingham scarf (20 x 60 cm, "
        "whole in view) against the same cloth in one look: build seconds and each "
        "build's peak memory, cold (empty cache) and warm (tables and fits cached).",
    ),
)


def number(value: float) -> str:
    """A figure at 4 significant digits (integers as they are)."""
    if isinstance(value, bool) or not isinstance(value, float):
        return str(value)
    if not math.isfinite(value):
        return str(value)
    return f"{value:.4g}"


def is_figures(value: object) -> bool:
    """A list of numbers (None where a figure is missing)."""
    return isinstance(value, (list, tuple)) and all(
        v is None or isinstance(v, (int, float)) for v in value
    )


def cell(value: object) -> str:
    if is_figures(value):
        return "(" + ", ".join("-" if v is None else number(v) for v in value) + ")"
    text = number(value) if isinstance(value, float) else str(value)
    return text.replace("|", "\\|")


def is_scalar(value: object) -> bool:
    return not isinstance(value, (dict, list, tuple)) or is_figures(value)


def is_records(value: object) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def is_named_records(value: object) -> bool:
    """A mapping of names to records (e.g. fiber -> its figures)."""
    return (
        isinstance(value, dict) and bool(value) and all(isinstance(v, dict) for v in value.values())
    )


def flat(record: dict, prefix: str = "") -> dict:
    """The record's figures as columns: nested mappings as dotted names; lists of more
    than ``MAX_FIGURES`` numbers (curves) and lists of records left out."""
    columns = {}
    for key, value in record.items():
        name = f"{prefix}{key}"
        if is_figures(value) and len(value) > MAX_FIGURES:
            continue
        if is_scalar(value):
            columns[name] = value
        elif isinstance(value, dict):
            columns.update(flat(value, name + "."))
    return columns


def records_table(records: list[dict]) -> list[str]:
    """A Markdown table of the records' figures (``flat``), then tables of their own
    record lists, each captioned by the record's scalars."""
    rows = [flat(record) for record in records]
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    lines = []
    if columns:
        lines += ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
        lines += [
            "| " + " | ".join(cell(r[c]) if c in r else "" for c in columns) + " |" for r in rows
        ]
    for record in records:
        caption = ", ".join(f"{k} {cell(v)}" for k, v in record.items() if is_scalar(v))
        for key, value in record.items():
            if is_records(value):
                lines += ["", f"*{key}* ({caption}):", ""] + records_table(value)
    return lines


def benchmark_section(benchmark: Benchmark, result: dict) -> list[str]:
    """The report's section for one benchmark's JSON."""
    lines = [f"## {benchmark.title}", "", benchmark.about, "", f"    {benchmark.command}", ""]
    for image, caption in benchmark.images:
        lines += [f"![{caption}](benchmarks/{image})", "", f"*{caption}*", ""]
    machine = result.get("machine", {})
    if machine:
        lines += ["Machine: " + ", ".join(f"{k} {v}" for k, v in machine.items()), ""]
    scalars = [(k, v) for k, v in result.items() if k != "machine" and is_scalar(v)]
    lines += [f"- {k}: {cell(v)}" for k, v in scalars if v is not None]
    lines += [""] if scalars else []
    for key, value in result.items():
        if is_records(value):
            lines += [f"### {key}", ""] + records_table(value) + [""]
        elif is_named_records(value):
            named = [{"name": name, **record} for name, record in value.items()]
            lines += [f"### {key}", ""] + records_table(named) + [""]
        elif isinstance(value, dict) and key != "machine":
            figures = flat(value)
            lines += [f"- {key}: " + ", ".join(f"{k} {cell(v)}" for k, v in figures.items()), ""]
    return lines
