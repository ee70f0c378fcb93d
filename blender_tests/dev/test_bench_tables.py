"""Benchmark JSON -> Markdown: every figure in the report is one the JSON holds."""

from fibercloth_dev.bench_tables import Benchmark, benchmark_section


def test_records_become_tables_with_nested_curves_under_their_record():
    result = {
        "machine": {"cpus": 2, "python": "3.11.7"},
        "seconds": 12.34567,
        "time_error": [
            {
                "fiber": "silk",
                "curve": [{"rays": 100, "error": 0.25}, {"rays": 400, "error": 0.125}],
            }
        ],
    }
    lines = benchmark_section(Benchmark("b", "B", "python b.py", "about"), result)
    text = "\n".join(lines)
    assert "Machine: cpus 2, python 3.11.7" in text and "- seconds: 12.35" in text
    assert "| fiber |\n|---|\n| silk |" in text
    assert "*curve* (fiber silk):" in text
    assert "| rays | error |\n|---|---|\n| 100 | 0.25 |\n| 400 | 0.125 |" in text
