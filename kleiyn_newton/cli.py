"""Command-line plumbing for train.py, play.py and the analysis commands: bad input ends in one line on stderr
and exit status 2."""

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


def parse_labelled_path(option: str, text: str, example: str) -> tuple[str, str]:
    """LABEL=PATH, one item of an option that names several runs (analysis.rsweep's and analysis.compare's --run)."""
    label, sep, path = text.partition("=")
    if not sep or not label or not path:
        raise UserError(f"bad {option} {text!r}: expected LABEL=PATH, e.g. {example}")
    return label, path


def check_within(option: str, values, bounds: tuple[float, float], what: str) -> None:
    """A UserError naming ``option`` unless each of ``values`` (a number or a list; None: not given) lies within
    ``bounds`` [m], which are what ``what`` supports."""
    lo, hi = bounds
    for v in values if isinstance(values, (list, tuple)) else [] if values is None else [values]:
        if not lo <= v <= hi:
            raise UserError(f"{option} {v} m is outside what {what} supports ({lo:g} to {hi:g} m)")


def check_braced_share(share: float) -> None:
    """--braced-starts SHARE of the evaluations: a share of the episodes."""
    if not 0.0 <= share <= 1.0:
        raise UserError(f"--braced-starts {share} must be a share within 0 and 1")


def add_env_overrides_arg(p: argparse.ArgumentParser, example: str) -> None:
    """An evaluation's --set (env.<field>=VALUE items over the run's own settings; check them with
    ``check_env_overrides``, apply them with ``training.apply_overrides``); ``example``: the help's own."""
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                   help=f"evaluate under other settings than the run's: env.<field>=VALUE as train.py --set "
                        f"({example})")


def check_env_overrides(items: list[str]) -> None:
    """An evaluation's --set: env.<field>=VALUE only, since the policy's training settings are its own."""
    if any(not item.startswith("env.") for item in items):
        raise UserError("--set takes env.<field>=VALUE items (the policy's train.* settings are fixed)")


def add_wall_args(p: argparse.ArgumentParser, *, several_roughness: bool = False, prefix: str = "") -> None:
    """The evaluation chimneys' surface, shared by the commands that climb (play.py, analysis.climb, waist, rsweep):
    --roughness (``several_roughness``: a list of amplitudes, each its own chimneys), --boxes, --wall-seeds K and
    --first-wall-seed S, passed on to ``evaluation.climb_condition`` (check them, and --wall-width, with
    ``check_wall_args``); ``prefix`` starts each help (play.py's "climb: ")."""
    if several_roughness:
        p.add_argument("--roughness", type=float, nargs="+", default=None, metavar="R",
                       help=f"{prefix}wall roughness amplitudes [m] (default: 0 and the last training level's)")
    else:
        p.add_argument("--roughness", type=float, default=None, metavar="R",
                       help=f"{prefix}wall roughness amplitude [m] (default: the last training level's)")
    p.add_argument("--boxes", action="store_true",
                   help=f"{prefix}the chimneys as the training's boxes (the walls' roughness as steps between tiles "
                        "of the run's env.terrain_box_tile), not as meshes (the roughness field's smooth bumps)")
    p.add_argument("--wall-seeds", type=int, default=1, metavar="K",
                   help=f"{prefix}chimneys per condition, each with its own wall roughness (seeds 0..K-1), the "
                        "episodes shared alike between them; it must divide --num-envs (default: 1)")
    p.add_argument("--first-wall-seed", type=int, default=0, metavar="S",
                   help=f"{prefix}the chimneys' seeds are S..S+K-1 (default: 0, no training wall's; a training "
                        "cell's seed, e.g. 45 for the last level's 0.90 m one, evaluates on the walls it trained on)")


def check_wall_args(args: argparse.Namespace) -> None:
    """--roughness and --wall-width within what the chimney terrain supports, and --wall-seeds sharing --num-envs
    episodes alike between the walls (checked before anything is built)."""
    from kleiyn_newton import terrain as T  # noqa: PLC0415  (numpy and trimesh: not needed for --help)

    check_within("--wall-width", args.wall_width, T.EVAL_WIDTH_RANGE, "the chimney terrain")
    check_within("--roughness", args.roughness, T.EVAL_ROUGHNESS_RANGE, "the chimney terrain")
    if args.wall_seeds < 1 or args.num_envs % args.wall_seeds:
        raise UserError(f"--wall-seeds {args.wall_seeds} must be a positive divisor of --num-envs {args.num_envs}")


def add_evaluation_args(p: argparse.ArgumentParser, duration: float, duration_help: str | None = None) -> None:
    """The options every analysis command that evaluates policies shares: episode length, episodes per condition,
    device, seed, mean or sampled actions and output directory (check them with ``check_evaluation_args``)."""
    p.add_argument("--duration", type=float, default=duration,
                   help=duration_help or f"seconds per episode (default: {duration:g})")
    p.add_argument("--num-envs", type=int, default=64, help="episodes per condition (default: 64)")
    p.add_argument("--device", default=None, help="cuda, cuda:N or cpu (default: cuda if available)")
    p.add_argument("--seed", type=int, default=1, help="random seed of the evaluation (default: 1)")
    add_stochastic_arg(p)
    p.add_argument("--out", default="docs", help="output directory (default: docs)")


def add_stochastic_arg(p: argparse.ArgumentParser) -> None:
    """--stochastic, for play.py and every evaluating analysis: how the evaluated policies act."""
    p.add_argument("--stochastic", action="store_true",
                   help="sample actions from the policy's distribution, as training does (default: its mean)")


def check_evaluation_args(args: argparse.Namespace) -> None:
    if args.num_envs < 1 or args.duration <= 0:
        raise UserError("--num-envs and --duration must be positive")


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
