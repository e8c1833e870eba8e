"""analysis.scaling (issue 9's table and curve) on hand-made TensorBoard runs: samples/s, per GPU and efficiency
against values worked out by hand, the training-time axis, and one-line refusals of runs that cannot be compared."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from kleiyn_newton.analysis import scaling  # noqa: E402
from kleiyn_newton.cli import UserError  # noqa: E402


def _run(root: Path, name: str, processes: int, worlds: int, fps: list[float], success: list[float],
         task: str = "climb", card: str = "card") -> Path:
    """A run directory as train.py leaves it: config.json and the scalars the analysis reads, one value per
    iteration; every iteration takes 0.5 s of collection and 0.25 s of update."""
    from torch.utils.tensorboard import SummaryWriter

    run = root / name
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"env": {"task": task, "num_envs": worlds}, "train": {},
                                                 "processes": processes, "devices": [card] * processes}))
    writer = SummaryWriter(log_dir=str(run))
    for it, (f, s) in enumerate(zip(fps, success, strict=True)):
        writer.add_scalar("Perf/total_fps", f, it)
        writer.add_scalar("Perf/collection_time", 0.5, it)
        writer.add_scalar("Perf/learning_time", 0.25, it)
        writer.add_scalar("Episode/success", s, it)
    writer.close()
    return run


def test_scaling_table_and_curve_match_the_hand_computed_values(tmp_path, capsys):
    # K = 1: median past the first (warm-up) iteration of 1000, 1000, 1200 -> 1000 samples/s.
    # K = 2: of 1800, 1900, 1700 -> 1800 samples/s, 900 per GPU, efficiency 900 / 1000 = 0.9.
    one = _run(tmp_path, "k1", 1, 64, [100, 1000, 1000, 1200], [0.0, 0.1, 0.2, 0.3])
    two = _run(tmp_path, "k2", 2, 64, [50, 1800, 1900, 1700], [0.0, 0.2, 0.4, 0.6])
    out = tmp_path / "out"
    assert scaling.main([str(two), str(one), "--out", str(out), "--window", "2"]) == 0
    rows = json.loads((out / "scaling.json").read_text())["rows"]
    assert [r["processes"] for r in rows] == [1, 2]  # sorted by K whatever the order given
    assert [r["samples_per_s"] for r in rows] == pytest.approx([1000.0, 1800.0])
    assert [r["samples_per_s_per_gpu"] for r in rows] == pytest.approx([1000.0, 900.0])
    assert [r["efficiency"] for r in rows] == pytest.approx([1.0, 0.9])
    assert [r["median_over_iterations"] for r in rows] == [3, 3]
    # four iterations of 0.75 s: 3 s = 0.05 min of training; the last two successes' mean
    assert [r["training_minutes"] for r in rows] == pytest.approx([0.05, 0.05])
    assert [r["last_window_mean"] for r in rows] == pytest.approx([0.25, 0.5])
    assert (out / "scaling.png").stat().st_size > 0
    table = capsys.readouterr().out
    assert "| 2 | card, card | 64 | 1,800 | 900 | 0.90 |" in table


def test_scaling_curve_puts_each_iteration_at_its_cumulative_training_time(tmp_path):
    run = _run(tmp_path, "k1", 1, 8, [1, 1, 1], [0.0, 0.5, 1.0])
    scalars = scaling.read_scalars(run)
    minutes, values = scaling.curve(scalars, "Episode/success", run, *scaling.run_hours(scalars, run))
    assert list(minutes) == pytest.approx([0.75 / 60, 1.5 / 60, 2.25 / 60])
    assert list(values) == pytest.approx([0.0, 0.5, 1.0])


REFUSALS = {  # case -> (the second run's K, worlds, task, card; the options; what the one-line error says)
    "worlds": ((2, 32, "climb", "card"), [], "worlds per GPU"),
    "no_single": ((2, 64, "climb", "card"), [], "no run with K = 1"),
    "same_k": ((1, 64, "climb", "card"), [], "the same K"),
    "cards": ((2, 64, "climb", "other card"), [], "different devices"),
    "task": ((2, 64, "walk", "card"), [], "different tasks"),
    "tag": ((2, 64, "climb", "card"), ["--tag", "Episode/none"], "logged no Episode/none"),
    "skip": ((2, 64, "climb", "card"), ["--skip", "2"], "leaves none"),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_scaling_refuses_runs_it_cannot_compare(tmp_path, case):
    (k, worlds, task, card), options, message = REFUSALS[case]
    one = _run(tmp_path, "k1", 1, 64, [1000, 1000], [0.0, 0.1])
    other = _run(tmp_path, "other", k, worlds, [1800, 1800, 1800], [0.0, 0.1, 0.2], task=task, card=card)
    runs = [str(other)] if case == "no_single" else [str(one), str(other)]
    with pytest.raises(UserError, match=message):
        scaling.main([*runs, "--out", str(tmp_path / "out"), *options])
