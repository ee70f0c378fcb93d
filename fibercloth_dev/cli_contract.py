"""The command-line contract every FiberCloth script keeps (CLI, demo, benchmarks,
pictures): exit codes 0 done, 2 bad arguments or input (the message names the option,
field, object or file), 3 the work failed (I/O, render), 130 interrupted (SIGINT,
Ctrl-C), 143 terminated (SIGTERM); one line on stderr per failure and never a
traceback (FIBERCLOTH_DEBUG=1 shows it); options checked against their ranges before
any work starts. Commands with a JSON result (``run_command``) print exactly one JSON
document on stdout, on failure too: ``{"error": ..., "exit": code}``."""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import os
import platform
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Optional

from fibercloth_addon.core.base.errors import InputError, WorkError
from fibercloth_addon.core.base.storage import remove_live_temporaries

EXIT_OK, EXIT_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130
EXIT_TERMINATED = 128 + signal.SIGTERM  # 143
SIGNAL_EXITS = {signal.SIGINT: EXIT_INTERRUPTED, signal.SIGTERM: EXIT_TERMINATED}


class ArgumentError(InputError):
    """A command line the parser refused (its usage line is already printed)."""


class ScriptParser(argparse.ArgumentParser):
    """argparse that raises ``ArgumentError`` instead of exiting, so the contract
    (exit code 2, one line) holds for every script."""

    def error(self, message: str) -> None:
        self.print_usage(sys.stderr)
        raise ArgumentError(f"{self.prog}: {message}")


def picture_parser(prog: str, doc: str, output: Path, resolution: int) -> ScriptParser:
    """The parser of a script that renders pictures: ``--output`` (a folder, default
    ``output``), ``--resolution`` (px, default ``resolution``) and ``--samples`` (16)."""
    parser = ScriptParser(prog=prog, description=doc.split("\n\n")[0])
    parser.add_argument("--output", type=Path, default=output)
    parser.add_argument("--resolution", type=bounded_int(32, 2048), default=resolution)
    parser.add_argument("--samples", type=bounded_int(1, 4096), default=16)
    return parser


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
def stdout_to_stderr() -> Iterator[int]:
    """Send everything written to stdout (Python and Blender's C code alike) to stderr,
    so stdout can carry exactly one JSON document; yields a descriptor of the real
    stdout."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield saved
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def failure(code: int, message: str) -> tuple[int, dict]:
    """Report a failure on stderr (one line); returns (code, its JSON document)."""
    sys.stderr.write(f"{message}\n")
    return code, {"error": message, "exit": code}


def run_guarded(work: Callable[[], Optional[dict]]) -> tuple[int, dict]:
    """Run ``work()`` (which parses its arguments and returns a result dict, or None)
    under the contract; returns (exit code, result with ``total_s``), or on failure
    (exit code, ``{"error": message, "exit": code}``)."""
    start = time.perf_counter()
    try:
        result = work() or {}
    except SystemExit as done:  # --help printed its text
        return (EXIT_OK if not done.code else EXIT_INPUT), {}
    except KeyboardInterrupt:
        return failure(EXIT_INTERRUPTED, "interrupted")
    except InputError as error:
        return failure(EXIT_INPUT, f"error: {error}")
    except (WorkError, OSError) as error:
        return failure(EXIT_FAILED, f"failed: {error}")
    except MemoryError:
        return failure(
            EXIT_FAILED, "failed: out of memory (ask for fewer fibers, voxels or pixels)"
        )
    except Exception as error:  # noqa: BLE001 - the contract: no traceback reaches the user
        if os.environ.get("FIBERCLOTH_DEBUG"):
            traceback.print_exc()
        return failure(
            EXIT_FAILED,
            f"failed: internal error {type(error).__name__}: {error} "
            "(FIBERCLOTH_DEBUG=1 shows the traceback; please report it)",
        )
    result["total_s"] = time.perf_counter() - start
    return EXIT_OK, result


def end_on_signals(json_fd: Optional[int]) -> None:
    """End the process on SIGINT or SIGTERM, whatever the main thread is doing (a
    Cycles render holds it in C for minutes, where Python's own handler never runs):
    the signal wakes a watcher thread, which removes the temporary files being
    written (the previous outputs stay as they were), stops worker processes, prints
    the failure (and its JSON document on ``json_fd`` when given) and exits 130 / 143."""
    read, write = os.pipe()
    os.set_blocking(write, False)
    for number in SIGNAL_EXITS:
        signal.signal(number, lambda *_: None)  # the watcher acts; the main thread goes on
    signal.set_wakeup_fd(write, warn_on_full_buffer=False)
    # A forked worker (the tracer's pool) must not report its own signals - a pool
    # ends its workers with SIGTERM - through this process's wakeup pipe.
    os.register_at_fork(after_in_child=_default_signals)

    def watch() -> None:
        number = os.read(read, 1)[0]
        code = SIGNAL_EXITS.get(number, 128 + number)
        remove_live_temporaries()
        for child in multiprocessing.active_children():
            child.kill()
        name = "interrupted" if code == EXIT_INTERRUPTED else "terminated"
        _, document = failure(code, f"\n{name} (signal {signal.Signals(number).name})")
        document["error"] = name
        if json_fd is not None:
            os.write(json_fd, (json.dumps(document) + "\n").encode())
        # The main thread runs on meanwhile: a writer (Blender's .blend, "<name>@" then
        # renamed) may have finished a temporary since the first removal (seen under
        # load: a .scene-XXXX.blend left). Remove again, the last thing before exiting.
        remove_live_temporaries()
        os._exit(code)

    threading.Thread(target=watch, name="fibercloth-signals", daemon=True).start()


def _default_signals() -> None:
    """Signals as a fresh process has them (a forked worker's)."""
    signal.set_wakeup_fd(-1)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def run_command(work: Callable[[], Optional[dict]], json_output: bool) -> int:
    """A command under the whole contract: its own output (Blender's included) on
    stderr, signals ending it cleanly (``end_on_signals``), and with ``json_output``
    one JSON document on stdout - its result, or ``{"error": ..., "exit": code}``;
    without, the result as a ``done:`` line on stderr. Returns the exit code."""
    with stdout_to_stderr() as real_stdout:
        end_on_signals(real_stdout if json_output else None)
        code, result = run_guarded(work)
    if json_output and (result or code != EXIT_OK):
        print(json.dumps(result, allow_nan=False), flush=True)
    elif code == EXIT_OK and result:
        sys.stderr.write(f"done: {json.dumps(result)}\n")
    return code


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
