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


@dataclass(frozen=True)
class Benchmark:
    """A benchmark the report knows: its JSON file, title and the command that writes it."""

    name: str
    title: str
    command: str
    about: str


BENCHMARKS = (
    Benchmark(
        "version_matrix",
        "The suite on each Blender line",
        "python scripts/version_matrix.py --output docs/benchmarks/version_matrix.json",
        "`make test`'s suite on the bpy wheels of Blender 4.2 LTS, 4.5 LTS and 5.0: passed, "
        "failed and skipped tests and the wall time of each (what `make test-lts` runs).",
    ),
    Benchmark(
        "bench_tracer",
        "Tracer: throughput, and bake time against table error",
        "python scripts/bench_tracer.py --output docs/benchmarks/bench_tracer.json",
        "Path segments per second of the Monte-Carlo tracer, and each fiber's table error "
        "against a 4x reference as the ray budget grows.",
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
        "Each dye at each depth of shade: mu_a and the colour through the yarn.",
    ),
    Benchmark(
        "bench_volume",
        "Structured volume: transmittance laws against explicit fibers",
        "python scripts/bench_volume.py --skip-render --output docs/benchmarks/bench_volume.json",
        "Gamma and Beer-Lambert transmittance against rays traced through the real fibers, "
        "with voxelization time and grid sizes.",
    ),
    Benchmark(
        "bench_geometry",
        "Geometry: yarn, swatch and knit build times and sizes",
        "python scripts/bench_geometry.py --output docs/benchmarks/bench_geometry.json",
        "Median build times over repeats, point counts and memory.",
    ),
)


def number(value: float) -> str:
    """A figure at 4 significant digits (integers as they are)."""
    if isinstance(value, bool) or not isinstance(value, float):
        return str(value)
    if not math.isfinite(value):
        return str(value)
    return f"{value:.4g}"


def cell(value: object) -> str:
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
        return "(" + ", ".join(number(v) for v in value) + ")"
    text = number(value) if isinstance(value, float) else str(value)
    return text.replace("|", "\\|")


def is_scalar(value: object) -> bool:
    return not isinstance(value, (dict, list, tuple)) or (
        isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value)
    )


def is_records(value: object) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def records_table(records: list[dict]) -> list[str]:
    """A Markdown table of the records' scalar fields, then tables of their own record
    lists, each captioned by the record's scalars."""
    columns: list[str] = []
    for record in records:
        columns += [k for k, v in record.items() if is_scalar(v) and k not in columns]
    lines = []
    if columns:
        lines += ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
        lines += [
            "| " + " | ".join(cell(r[c]) if c in r else "" for c in columns) + " |" for r in records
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
    machine = result.get("machine", {})
    if machine:
        lines += ["Machine: " + ", ".join(f"{k} {v}" for k, v in machine.items()), ""]
    scalars = [(k, v) for k, v in result.items() if k != "machine" and is_scalar(v)]
    lines += [f"- {k}: {cell(v)}" for k, v in scalars] + ([""] if scalars else [])
    for key, value in result.items():
        if is_records(value):
            lines += [f"### {key}", ""] + records_table(value) + [""]
        elif isinstance(value, dict) and key != "machine":
            inner = [(k, v) for k, v in value.items() if is_scalar(v)]
            lines += [f"- {key}: " + ", ".join(f"{k} {cell(v)}" for k, v in inner), ""]
    return lines
