"""Where a run's worlds stand in its curricula, read from a checkpoint: how many worlds sit at each terrain level and,
with the climbing task's weight assist, the gravity scale they carry there (mean, range, share at full weight).
TensorBoard logs only the means over all worlds; this says whether the easy levels already climb at full weight
while the hard ones hold the mean down.

    python -m kleiyn_newton.analysis.curriculum logs/climb/RUN [--json PATH]

A run directory picks its latest checkpoint. The levels and scales are those saved with it (the environment's
state_dict), not a new rollout: no simulation, no GPU.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from kleiyn_newton.cli import ArgumentParser, UserError, run_main


def level_table(level: np.ndarray, weight: np.ndarray | None) -> list[dict]:
    """One row per level that holds a world: the world count and, with ``weight`` (each world's gravity scale), its
    mean, minimum, maximum and the share of the level's worlds at full weight (scale 1)."""
    rows = []
    for lv in np.unique(level):
        at = level == lv
        row = {"level": int(lv), "worlds": int(at.sum())}
        if weight is not None:
            w = weight[at]
            row |= {"weight_mean": float(w.mean()), "weight_min": float(w.min()), "weight_max": float(w.max()),
                    "full_weight_share": float((w >= 1.0).mean())}
        rows.append(row)
    return rows


def read_env_state(path: Path) -> tuple[Path, int, np.ndarray, np.ndarray | None]:
    """(checkpoint, iteration, levels, weight scales or None) of a checkpoint file or run directory."""
    from kleiyn_newton import training as tr  # noqa: PLC0415

    ckpt = tr.find_checkpoint(path)
    data = tr.read_checkpoint(ckpt)
    state = data.get("env_state")
    if not isinstance(state, dict) or "level" not in state:
        raise UserError(f"{ckpt} holds no environment state (levels): saved by an older train.py")
    level = np.asarray(state["level"]).astype(int)
    weight = state.get("weight_scale")
    return ckpt, int(data.get("iter", 0)), level, None if weight is None else np.asarray(weight, dtype=float)


def format_table(rows: list[dict]) -> str:
    weighted = "weight_mean" in rows[0]
    head = "| level | worlds |" + (" weight mean | min | max | at full weight |" if weighted else "")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        line = f"| {r['level']} | {r['worlds']} |"
        if weighted:
            line += (f" {r['weight_mean']:.3f} | {r['weight_min']:.2f} | {r['weight_max']:.2f} |"
                     f" {r['full_weight_share']:.2f} |")
        lines.append(line)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m kleiyn_newton.analysis.curriculum", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", help="checkpoint file, or run directory (latest checkpoint)")
    p.add_argument("--json", default=None, metavar="PATH", help="also write the table as JSON")
    args = p.parse_args(argv)
    ckpt, iteration, level, weight = read_env_state(Path(args.checkpoint))
    rows = level_table(level, weight)
    summary = f"{ckpt} (iteration {iteration}): {len(level)} worlds, mean level {level.mean():.2f}"
    if weight is not None:
        summary += f", mean weight {weight.mean():.3f}, at full weight {(weight >= 1.0).mean():.2f}"
    print(summary)
    print(format_table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps({"checkpoint": str(ckpt), "iteration": iteration, "levels": rows},
                                              indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
