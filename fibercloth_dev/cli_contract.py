"""The command-line contract every FiberCloth script keeps (CLI, demo, benchmarks,
pictures): exit codes 0 done, 2 bad arguments or input (the message names the option,
field, object or file), 3 the work failed (I/O, render), 130 interrupted; one line on
stderr per failure and never a traceback (FIBERCLOTH_DEBUG=1 shows it); options
checked against their ranges before any work starts."""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from typing import Optional

from fibercloth_addon.core.base.errors import InputError, WorkError

EXIT_OK, EXIT_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130


class ArgumentError(InputError):
    """A command line the parser refused (its usage line is already printed)."""


class ScriptParser(argparse.ArgumentParser):
    """argparse that raises ``ArgumentError`` instead of exiting, so the contract
    (exit code 2, one line) holds for every script."""

    def error(self, message: str) -> None:
        self.print_usage(sys.stderr)
        raise ArgumentError(f"{self.prog}: {message}")


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: an integer in [low, high]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is outside [{low}, {high}]")
        return value

    return parse


def bounded_float(low: float, high: float, low_open: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite real in [low, high] (or (low, high])."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        below = value <= low if low_open else value < low
        if value != value or below or value > high:
            bracket = "(" if low_open else "["
            raise argparse.ArgumentTypeError(f"{value:g} is outside {bracket}{low:g}, {high:g}]")
        return value

    return parse


def name_list(options: "list[str] | dict") -> Callable[[str], list[str]]:
    """An argparse type: a comma-separated list of known names."""

    def parse(text: str) -> list[str]:
        names = [n for n in text.split(",") if n]
        unknown = [n for n in names if n not in options]
        if not names or unknown:
            raise argparse.ArgumentTypeError(
                f"unknown {unknown or 'empty list'}; choose from {sorted(options)}"
            )
        return names

    return parse


def int_list(low: int, high: int) -> Callable[[str], list[int]]:
    """An argparse type: a comma-separated list of integers in [low, high]."""
    one = bounded_int(low, high)
    return lambda text: [one(n) for n in text.split(",") if n] or one("")


class ProgressBar:
    """A one-line terminal progress bar on stderr: ``ProgressBar("bake")(0.5)``."""

    def __init__(self, label: str, width: int = 30) -> None:
        self.label, self.width, self.shown = label, width, -1

    def __call__(self, fraction: float) -> None:
        filled = int(round(max(0.0, min(1.0, fraction)) * self.width))
        if filled != self.shown:
            self.shown = filled
            sys.stderr.write(
                f"\r{self.label:8s} [{'#' * filled}{'.' * (self.width - filled)}] "
                f"{100 * fraction:5.1f} %"
            )
            if filled == self.width:
                sys.stderr.write("\n")
            sys.stderr.flush()


@contextlib.contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Send everything written to stdout (Python and Blender's C code alike) to stderr,
    so stdout can carry exactly one JSON document."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def run_guarded(work: Callable[[], Optional[dict]]) -> tuple[int, dict]:
    """Run ``work()`` (which parses its arguments and returns a result dict, or None)
    under the contract; returns (exit code, result with ``total_s``)."""
    start = time.perf_counter()
    try:
        result = work() or {}
    except SystemExit as done:  # --help printed its text
        return (EXIT_OK if not done.code else EXIT_INPUT), {}
    except KeyboardInterrupt:
        sys.stderr.write("\ninterrupted\n")
        return EXIT_INTERRUPTED, {}
    except InputError as error:
        sys.stderr.write(f"error: {error}\n")
        return EXIT_INPUT, {}
    except (WorkError, OSError) as error:
        sys.stderr.write(f"failed: {error}\n")
        return EXIT_FAILED, {}
    except MemoryError:
        sys.stderr.write("failed: out of memory (ask for fewer fibers, voxels or pixels)\n")
        return EXIT_FAILED, {}
    except Exception as error:  # noqa: BLE001 - the contract: no traceback reaches the user
        if os.environ.get("FIBERCLOTH_DEBUG"):
            traceback.print_exc()
        sys.stderr.write(
            f"failed: internal error {type(error).__name__}: {error} "
            "(FIBERCLOTH_DEBUG=1 shows the traceback; please report it)\n"
        )
        return EXIT_FAILED, {}
    result["total_s"] = time.perf_counter() - start
    return EXIT_OK, result


def run_script(main: Callable[[], Optional[dict]]) -> int:
    """Exit code of a script's ``main`` under the contract (its own output as is)."""
    return run_guarded(main)[0]


def exit_script(code: int) -> None:
    """Leave a script with ``code`` (through ``blender.compat.exit_process`` once bpy is
    loaded: the bpy 4.2 wheel would otherwise crash at shutdown and turn the code into
    SIGSEGV)."""
    if "bpy" in sys.modules:
        from fibercloth_addon.blender.compat import exit_process

        exit_process(code)
    sys.exit(code)


def machine_facts() -> dict:
    """What a benchmark ran on: platform, CPU count, Python, numpy and (when loaded) the
    Blender version."""
    import numpy

    facts = {
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
    }
    bpy = sys.modules.get("bpy")
    if bpy is not None:
        facts["blender"] = bpy.app.version_string
    return facts
