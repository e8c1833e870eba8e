"""Command-line plumbing for train.py and play.py: bad input ends in one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import threading
import time


class UserError(Exception):
    """Bad input from the user: reported as one line, exit status 2, no traceback."""


class ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def check_within(option: str, values, bounds: tuple[float, float], what: str) -> None:
    """A UserError naming ``option`` unless each of ``values`` (a number or a list; None: not given) lies within
    ``bounds`` [m], which are what ``what`` supports."""
    lo, hi = bounds
    for v in values if isinstance(values, (list, tuple)) else [] if values is None else [values]:
        if not lo <= v <= hi:
            raise UserError(f"{option} {v} m is outside what {what} supports ({lo:g} to {hi:g} m)")


def run_main(main) -> int:
    """Run ``main()``; a user error (bad option, missing or damaged file, impossible configuration) becomes a
    one-line message instead of a traceback."""
    prog = sys.argv[0].rsplit("/", 1)[-1]
    try:
        return main()
    except (UserError, ValueError, FileNotFoundError) as exc:
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"{prog}: error: {message}", file=sys.stderr)
        return 2


def init_warp() -> None:
    """Initialise Warp quietly: no banner or per-module load lines, and no native "could not load the CUDA driver"
    warning on machines without a GPU (``resolve_device`` falls back to the CPU and says so)."""
    import warp as wp  # noqa: PLC0415

    wp.config.log_level = wp.LOG_WARNING
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def load_stack(device: str | None) -> str:
    """Load Newton, Warp and rsl-rl for a command that evaluates policies, saying so (it takes seconds); returns the
    device to run on: ``device``, else cuda when there is a GPU, else cpu."""
    print("kleiyn-newton: loading Newton, Warp and rsl-rl ...", flush=True)
    init_warp()
    import torch  # noqa: PLC0415

    return device or ("cuda" if torch.cuda.is_available() else "cpu")


@contextlib.contextmanager
def heartbeat(what: str, every: float = 20.0):
    """Print a line every ``every`` seconds while a long step runs (building worlds compiles kernels on first use)."""
    start = time.time()
    stop = threading.Event()

    def beat():
        while not stop.wait(every):
            print(f"  ... {what}: {time.time() - start:.0f} s (Warp compiles kernels on first use)", flush=True)

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
