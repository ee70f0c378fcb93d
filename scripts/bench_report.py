"""Write docs/benchmarks.md from the benchmarks' JSON in docs/benchmarks/ (each written by
the command its section names), so the documented figures are the measured ones.

    python scripts/bench_report.py [--folder docs/benchmarks] [--output docs/benchmarks.md]
"""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

from fibercloth_addon.core.base.storage import atomic_write_path
from fibercloth_dev.bench_tables import BENCHMARKS, benchmark_section
from fibercloth_dev.cli_contract import ScriptParser, exit_script, run_script

HEADER = """# Benchmarks

Written by `python scripts/bench_report.py` from the JSON in `docs/benchmarks/`; each
section names the command that wrote its JSON (run it, then the report, to refresh a
section). Times are medians of one run on the machine named; compare ratios within a
section, not across machines. Benchmarks with no JSON yet are listed at the end.
"""


def report(folder: Path) -> str:
    lines, missing = [HEADER], []
    for benchmark in BENCHMARKS:
        path = folder / f"{benchmark.name}.json"
        if not path.exists():
            missing.append(f"- {benchmark.title}: `{benchmark.command}`")
            continue
        lines += benchmark_section(benchmark, json.loads(path.read_text()))
    if missing:
        lines += ["## Not yet measured here", ""] + missing + [""]
    return "\n".join(lines).rstrip("\n") + "\n"


def main() -> None:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", type=Path, default=ROOT / "docs" / "benchmarks")
    parser.add_argument("--output", type=Path, default=ROOT / "docs" / "benchmarks.md")
    args = parser.parse_args()
    text = report(args.folder)
    atomic_write_path(args.output, lambda tmp: tmp.write_text(text))
    print(f"wrote {args.output}")


if __name__ == "__main__":
    exit_script(run_script(main))
