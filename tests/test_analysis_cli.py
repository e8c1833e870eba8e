"""The analyses' commands end to end on the CPU with tiny untrained policies: they run from a clean checkout and
write their figures and tables (the numbers mean nothing here; the GPU runs make them)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import train  # noqa: E402
from kleiyn_newton.analysis import checkpoints, climb, compare, curriculum, curves, rsweep, waist, walk  # noqa: E402
from kleiyn_newton.cli import UserError  # noqa: E402


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One-iteration climbing runs of 4 worlds, with and without the waist."""
    logdir = tmp_path_factory.mktemp("analysis_runs")
    for name, extra in (("waist", []), ("no_waist", ["--no-waist"])):
        assert train.main(["--task", "climb", "--num-envs", "4", "--max-iterations", "1", "--device", "cpu",
                           "--logdir", str(logdir), "--run-name", name, *extra]) == 0
    return logdir / "climb"


def test_waist_ablation_writes_its_figures_and_table(runs, tmp_path, capsys):
    out = tmp_path / "docs"
    assert waist.main(["--waist", str(runs / "waist"), "--no-waist", str(runs / "no_waist"), "--wall-width", "0.9",
                       "1.0", "--vz", "0.2", "0.4", "--vz-trace", "0.4", "--duration", "0.2", "--num-envs", "2",
                       "--device", "cpu", "--out", str(out)]) == 0
    for name in ("waist_tracking.png", "waist_vz.png", "waist_torques.png"):
        assert (out / name).stat().st_size > 10_000
    data = json.loads((out / "waist.json").read_text())
    assert len(data["rows"]) == 2 * 2 * 2  # models x widths x speeds
    row = data["rows"][0]
    assert set(row["torque_peak"]) == set(row["torque_mean"]) and len(row["torque_peak"]) == 13
    assert all(row["torque_peak"][j] >= row["torque_mean"][j] >= 0 for j in row["torque_peak"])
    assert "| 900 | 0.2 |" in capsys.readouterr().out
    with pytest.raises(UserError, match="trained with"):  # the models swapped
        waist.main(["--waist", str(runs / "no_waist"), "--no-waist", str(runs / "waist"), "--wall-width", "0.9",
                    "--vz", "0.4", "--duration", "0.1", "--num-envs", "1", "--device", "cpu", "--out", str(out)])


def test_rsweep_and_curves_write_their_outputs(runs, tmp_path):
    out = tmp_path / "docs"
    assert rsweep.main(["--run", f"cgcl={runs / 'waist'}", "--duration", "0.2", "--num-envs", "2", "--device", "cpu",
                        "--boxes", "--wall-seeds", "2", "--first-wall-seed", "300", "--out", str(out)]) == 0
    data = json.loads((out / "rsweep.json").read_text())
    assert data["terrain"] == "boxes" and (data["wall_seeds"], data["first_wall_seed"]) == (2, 300)
    assert [r["label"] for r in data["rows"]] == ["cgcl"] and data["rows"][0]["iterations"] == 1
    assert data["rows"][0]["velocity_error_integral"] >= 0 and (out / "rsweep_z.png").is_file()
    assert not (out / "rsweep_r.png").exists()  # against r: only with a fixed-r run
    assert curves.main([str(runs / "waist"), "--out", str(out / "curves.png")]) == 0
    assert (out / "curves.png").stat().st_size > 10_000


def test_rsweep_against_radius_sorts_the_fixed_arms_and_sets_cgcl_apart(tmp_path):
    rows = [{"label": "r0.22", "fixed_radius": 0.22, "max_height_m": 0.7, "velocity_error_integral": 2.4},
            {"label": "cgcl", "fixed_radius": None, "max_height_m": 1.5, "velocity_error_integral": 1.8},
            {"label": "r0.30", "fixed_radius": 0.30, "max_height_m": 1.1, "velocity_error_integral": 2.0},
            {"label": "r0.26", "fixed_radius": 0.26, "max_height_m": 0.9, "velocity_error_integral": 2.2}]
    radii, heights, cgcl = rsweep.radius_series(rows, "max_height_m")
    assert radii.tolist() == [0.22, 0.26, 0.30] and heights.tolist() == [0.7, 0.9, 1.1]
    assert cgcl == [("cgcl", 1.5)]
    assert rsweep.plot_against_radius(rows, tmp_path / "r.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def walk_run(tmp_path_factory):
    """A one-iteration walking run of 4 worlds."""
    logdir = tmp_path_factory.mktemp("walk_runs")
    assert train.main(["--task", "walk", "--num-envs", "4", "--max-iterations", "1", "--device", "cpu",
                       "--logdir", str(logdir), "--run-name", "w"]) == 0
    return logdir / "walk" / "w"


def test_walking_analysis_writes_its_figures_and_table(runs, walk_run, tmp_path, capsys):
    out = tmp_path / "docs"
    assert walk.main(["--checkpoint", str(walk_run), "--vx", "0.5", "1.0", "--duration", "0.2",
                      "--num-envs", "2", "--device", "cpu", "--out", str(out)]) == 0
    for name in ("walk_tracking.png", "walk_stairs.png"):
        assert (out / name).stat().st_size > 10_000
    rows = json.loads((out / "walk.json").read_text())["rows"]
    assert [(r["ground"], r["vx_ref_mps"]) for r in rows] == [
        ("flat", 0.5), ("flat", 1.0), ("stairs_up", 0.5), ("stairs_up", 1.0), ("stairs_down", 0.5),
        ("stairs_down", 1.0)]  # --stairs-vx's default: both speeds
    assert all(r["step_height_m"] == 0.15 and r["steps_crossed"] >= 0 for r in rows[2:])
    assert "| stairs_up | 0.50 |" in capsys.readouterr().out
    with pytest.raises(UserError, match="not a walking one"):
        walk.main(["--checkpoint", str(runs / "waist"), "--duration", "0.1", "--num-envs", "1", "--device", "cpu",
                   "--out", str(out)])


@pytest.mark.parametrize("command", [climb, waist, walk, rsweep, checkpoints])
def test_evaluations_refuse_empty_conditions(command):
    """No episodes or no seconds per episode: refused before anything is built."""
    required = {climb: ["--checkpoint", "x"], waist: ["--waist", "x", "--no-waist", "y"], walk: ["--checkpoint", "x"],
                rsweep: ["--run", "a=x"], checkpoints: ["x"]}[command]
    for bad in (["--num-envs", "0"], ["--duration", "0"]):
        with pytest.raises(UserError, match="must be positive"):
            command.main(required + bad)


@pytest.mark.parametrize("command", [climb, waist, rsweep])
def test_climbing_evaluations_refuse_walls_the_terrain_cannot_build(command):
    """A roughness or a chimney width outside the chimney terrain's range (terrain.EVAL_*_RANGE: 0-0.1 m,
    0.6-2.0 m): one UserError naming the option, before anything is built (no checkpoint is read: "x" is none)."""
    required = {climb: ["--checkpoint", "x"], waist: ["--waist", "x", "--no-waist", "y"],
                rsweep: ["--run", "a=x"]}[command]
    for option, bad in (("--roughness", "0.2"), ("--roughness", "-0.01"), ("--wall-width", "0.5"),
                        ("--wall-width", "2.5")):
        with pytest.raises(UserError, match=f"^{option} {float(bad)} m is outside"):
            command.main(required + [option, bad])


def test_evaluations_sample_the_actions_when_asked(runs, walk_run, tmp_path, monkeypatch):
    """--stochastic reaches every analysis's rollouts (evaluation.load_policy then samples the checkpoint's action
    distribution; tests/test_cli.py checks that sampling); without it, the mean actions."""
    from kleiyn_newton import evaluation as ev

    asked = []

    def record(*args, stochastic, **kwargs):
        asked.append(stochastic)
        raise StopIteration  # nothing to simulate: only the request matters

    monkeypatch.setattr(ev, "climb_condition", record)
    monkeypatch.setattr(ev, "walk_condition", record)
    waist_run = str(runs / "waist")
    for command, required in ((climb, ["--checkpoint", waist_run]), (walk, ["--checkpoint", str(walk_run)]),
                              (waist, ["--waist", waist_run, "--no-waist", str(runs / "no_waist")]),
                              (rsweep, ["--run", f"a={waist_run}"]), (checkpoints, [waist_run])):
        for extra in ([], ["--stochastic"]):
            with pytest.raises(StopIteration):
                command.main(required + ["--device", "cpu", "--out", str(tmp_path)] + extra)
            assert asked.pop() == bool(extra), command.__name__


def test_curves_take_the_task_from_the_run_config(runs, walk_run, tmp_path):
    """Both tasks log the same episode tags, so the panels follow config.json's task."""
    assert curves.run_task(walk_run) == "walk" and curves.run_task(runs / "waist") == "climb"
    assert curves.run_task(tmp_path) == "climb"  # no config.json: the default
    (tmp_path / "config.json").write_text('{"env": {"task": "swim"}}')
    with pytest.raises(UserError, match="unknown task"):
        curves.run_task(tmp_path)


def test_climbing_evaluation_writes_its_figures_table_and_target(runs, walk_run, tmp_path, capsys):
    args = climb.build_parser().parse_args(["--checkpoint", "x", "--wall-width", "1.1", "0.75", "--vz", "0.2", "0.5"])
    # every width at 0.5 m/s, and the 0.90 m wall (not among the widths) at each --vz
    assert climb.conditions(args) == [(0.75, [0.5]), (0.9, [0.2, 0.5]), (1.1, [0.5])]
    out = tmp_path / "docs"
    assert climb.main(["--checkpoint", str(runs / "waist"), "--wall-width", "0.9", "--vz", "0.3", "0.5",
                       "--roughness", "0", "0.02", "--duration", "0.2", "--num-envs", "2", "--wall-seeds", "2",
                       "--device", "cpu", "--out", str(out),
                       "--set", "env.randomization.foot_friction=(0.7,0.95)"]) == 0
    for name in ("climb_widths.png", "climb_zt.png", "climb_speeds.png"):
        assert (out / name).stat().st_size > 10_000
    written = json.loads((out / "climb.json").read_text())
    assert written["overrides"] == ["env.randomization.foot_friction=(0.7,0.95)"] and written["terrain"] == "meshes"
    rows = written["rows"]
    assert [(r["roughness_m"], r["vz_ref_mps"]) for r in rows] == [(0.0, 0.3), (0.0, 0.5), (0.02, 0.3), (0.02, 0.5)]
    # --wall-seeds 2: one episode per seed; equal shares, so the condition's rate is the mean of the seeds' rates
    assert written["wall_seeds"] == 2
    for r in rows:
        assert len(r["success_per_wall_seed"]) == 2
        assert r["success_rate"] == pytest.approx(sum(r["success_per_wall_seed"]) / 2)
        assert r["max_height_m"] == pytest.approx(sum(r["highest_waist_per_wall_seed_m"]) / 2)
    printed = capsys.readouterr().out
    assert "| 20 | 900 | 0.5 |" in printed and "target (0.90 m at 0.5 m/s" in printed
    assert "success per wall seed |" in printed
    reached = {"wall_width_m": 0.9, "vz_ref_mps": 0.5, "success_rate": 0.95, "mean_climb_speed_mps": 0.31,
               "roughness_m": 0.0}
    assert "holds" in climb.target_line([reached])
    assert "not reached" in climb.target_line([reached, {**reached, "success_rate": 0.85}])
    assert "not reached" in climb.target_line([{**reached, "mean_climb_speed_mps": None}])  # none climbed
    with pytest.raises(UserError, match="not a climbing one"):
        climb.main(["--checkpoint", str(walk_run), "--num-envs", "1", "--device", "cpu", "--out", str(out)])
    with pytest.raises(UserError, match="env.<field>"):  # the policy's training settings are its own
        climb.main(["--checkpoint", str(runs / "waist"), "--set", "train.algorithm.gamma=0.9"])
    for bad in ("2", "0"):  # the seeds' shares would differ; no chimney at all
        with pytest.raises(UserError, match="positive divisor of --num-envs"):
            climb.main(["--checkpoint", str(runs / "waist"), "--num-envs", "3", "--wall-seeds", bad])


def test_curves_read_a_forked_run_with_its_own_iterations_and_the_action_std(tmp_path):
    """A run forked from another's checkpoint logs from its parent's iteration on: the title counts that span and
    the summed collection + update time; the action std has its panel. The events are written by hand here."""
    from torch.utils.tensorboard import SummaryWriter  # noqa: PLC0415

    run = tmp_path / "forked"
    writer = SummaryWriter(str(run))
    for it in range(3775, 3780):
        writer.add_scalar("Perf/collection_time", 6.0, it)
        writer.add_scalar("Perf/learning_time", 1.5, it)
        writer.add_scalar("Policy/mean_std", 0.2 - 0.01 * (it - 3775), it)
    writer.close()
    scalars = curves.read_scalars(run)
    assert scalars["Policy/mean_std"][0].tolist() == list(range(3775, 3780))
    assert scalars["Policy/mean_std"][1] == pytest.approx([0.2, 0.19, 0.18, 0.17, 0.16])
    # 5 iterations of 6 + 1.5 s: 37.5 s = 0.6 min (one decimal)
    assert curves.heading("forked", scalars, 20) == (
        "forked: iterations 3775-3779 (5 logged), 0.6 min of training (collection + update; smoothed over 20 "
        "iterations)")
    assert curves.heading("forked", {"Policy/mean_std": scalars["Policy/mean_std"]}, 20) is None
    assert "action std" in curves.PANELS["climb"] and "action std" in curves.PANELS["walk"]
    assert curves.main([str(run), "--out", str(tmp_path / "c.png")]) == 0  # climb: 8 panels
    assert (tmp_path / "c.png").stat().st_size > 10_000
    assert curves.plot(run, tmp_path / "w.png", task="walk").stat().st_size > 10_000  # 7: one slot hidden


def test_curriculum_summary_counts_the_worlds_per_level_and_their_weight(runs, tmp_path, capsys):
    """Six worlds on levels 0, 0, 0, 2, 2, 5 with gravity scales written by hand: per level the count, the mean,
    range and the share at full weight, as computed here by hand; a run without the assist has counts only."""
    import torch  # noqa: PLC0415

    run = tmp_path / "climb_run"
    run.mkdir()
    state = {"global_step": 100, "level": torch.tensor([0, 2, 0, 5, 2, 0], dtype=torch.int32),
             "weight_scale": torch.tensor([1.0, 0.6, 0.8, 0.35, 1.0, 1.0])}
    torch.save({"actor_state_dict": {}, "iter": 42, "env_state": state}, run / "model_42.pt")
    assert curriculum.main([str(run), "--json", str(tmp_path / "c.json")]) == 0
    rows = json.loads((tmp_path / "c.json").read_text())["levels"]
    assert [(r["level"], r["worlds"]) for r in rows] == [(0, 3), (2, 2), (5, 1)]
    assert [r["weight_mean"] for r in rows] == pytest.approx([2.8 / 3, 0.8, 0.35])
    assert [r["weight_min"] for r in rows] == pytest.approx([0.8, 0.6, 0.35])
    assert [r["weight_max"] for r in rows] == pytest.approx([1.0, 1.0, 0.35])
    assert [r["full_weight_share"] for r in rows] == pytest.approx([2 / 3, 0.5, 0.0])
    out = capsys.readouterr().out
    assert "(iteration 42): 6 worlds, mean level 1.50, mean weight 0.792, at full weight 0.50" in out
    assert "| 0 | 3 | 0.933 | 0.80 | 1.00 | 0.67 |" in out
    assert curriculum.main([str(runs / "waist")]) == 0  # a real run's checkpoint, no weight assist: counts only
    assert "| 0 | 4 |" in capsys.readouterr().out
    torch.save({"actor_state_dict": {}}, run / "model_43.pt")
    with pytest.raises(UserError, match="no environment state"):
        curriculum.main([str(run)])


def test_checkpoint_series_spaces_its_picks_and_writes_figure_and_table(runs, walk_run, tmp_path, capsys):
    """The picks by hand: from iteration 0, each next at least 120 later (150, 300), and the last (320) always;
    within [60, 260]: 100, then 250 (150 and 200 are under 120 after 100)."""
    its = [0, 50, 100, 150, 200, 250, 300, 320]
    assert checkpoints.spaced(its, 120) == [0, 3, 6, 7]
    assert checkpoints.spaced(its, 120, first=60, last=260) == [2, 5]
    assert checkpoints.spaced(its, 1000) == [0, 7] and checkpoints.spaced(its, 10, first=400) == []
    out = tmp_path / "docs"
    saved = sorted(int(p.stem.split("_")[1]) for p in (runs / "waist").glob("model_*.pt"))
    assert checkpoints.main([str(runs / "waist"), str(runs / "no_waist" / f"model_{saved[-1]}.pt"), "--every", "1",
                             "--duration", "0.2", "--num-envs", "2", "--device", "cpu", "--out", str(out),
                             "--name", "series"]) == 0
    assert (out / "series.png").stat().st_size > 10_000
    rows = json.loads((out / "series.json").read_text())["rows"]
    assert [(r["run"], r["iteration"]) for r in rows] == [("waist", i) for i in saved] + [("no_waist", saved[-1])]
    assert all(r["episodes"] == 2 and 0 <= r["falls"] <= 2 for r in rows)
    assert f"| no_waist | {saved[-1]} |" in capsys.readouterr().out
    with pytest.raises(UserError, match="not a climbing one"):
        checkpoints.main([str(walk_run), "--num-envs", "1", "--duration", "0.1", "--device", "cpu", "--out", str(out)])
    with pytest.raises(UserError, match="no checkpoint between"):
        checkpoints.main([str(runs / "waist"), "--first", "1000000", "--device", "cpu", "--out", str(out)])
    for bad, message in ((["--braced-starts", "1.5"], "share"), (["--set", "train.x=1"], "env.<field>"),
                         (["--every", "0"], "positive")):
        with pytest.raises(UserError, match=message):
            checkpoints.main([str(runs / "waist"), *bad])


def test_curves_table_means_the_first_and_last_window_within_the_bounds(tmp_path, capsys):
    """--table's start -> end means against hand-computed ones on hand-written events: values 0, 1, ..., 29 at
    iterations 100-129; within 105-124 and a window of 3 the first mean is (5 + 6 + 7) / 3 = 6, the last
    (22 + 23 + 24) / 3 = 23."""
    from torch.utils.tensorboard import SummaryWriter  # noqa: PLC0415

    run = tmp_path / "run"
    writer = SummaryWriter(str(run))
    for i in range(30):
        writer.add_scalar("Curriculum/weight", float(i), 100 + i)
        writer.add_scalar("Perf/collection_time", 2.0, 100 + i)
        writer.add_scalar("Perf/learning_time", 1.0, 100 + i)
        writer.add_scalar("Perf/total_fps", 1000.0 * (i % 7), 100 + i)
    writer.close()
    scalars = curves.read_scalars(run)
    rows = curves.start_end_means(scalars, ["Curriculum/weight", "Episode/fell"], first=105, last=124, window=3)
    assert len(rows) == 1  # Episode/fell was never logged
    tag, start, end, lo, hi = rows[0]
    assert (tag, lo, hi) == ("Curriculum/weight", 105, 124)
    assert start == pytest.approx(6.0) and end == pytest.approx(23.0)
    (_, start_all, end_all, lo_all, hi_all), = curves.start_end_means(scalars, ["Curriculum/weight"], window=30)
    assert start_all == end_all == pytest.approx(14.5) and (lo_all, hi_all) == (100, 129)  # open bounds: every point
    assert curves.main([str(run), "--out", str(tmp_path / "c.png"), "--table", "--window", "3", "--first", "105",
                        "--last", "124"]) == 0
    # 20 iterations of 3 s: 1 min; samples/s (i % 7) * 1000 for i = 5..24, whose 10th and 11th smallest are 3000
    assert curves.span_timing(scalars, 105, 124) == (20, pytest.approx(1.0), pytest.approx(3000.0))
    assert curves.span_timing(scalars, 200, None) is None
    out = capsys.readouterr().out
    assert "| Curriculum/weight | 6.000 | 23.000 | 105-124 |" in out
    assert "20 iterations logged, 1.0 min of collection + update, median 3,000 samples/s" in out
    with pytest.raises(UserError, match="--window"):
        curves.main([str(run), "--out", str(tmp_path / "c.png"), "--table", "--window", "0"])
    with pytest.raises(UserError, match="no logged iteration"):  # the range holds none of iterations 100-129
        curves.main([str(run), "--out", str(tmp_path / "c.png"), "--table", "--first", "200"])


def test_curves_take_overlapping_chunks_in_training_order_not_file_times(tmp_path):
    """A crashed chunk (iterations 0-9, value 1) and its rerun (5-9, value 2): the rerun wins where they overlap,
    by the creation times in the files' names, although a checkout left the crashed chunk's file newer on disk."""
    import os  # noqa: PLC0415

    from torch.utils.tensorboard import SummaryWriter  # noqa: PLC0415

    run = tmp_path / "run"
    for stamp, steps, value, mtime in ((1_000_000_000, range(10), 1.0, 3e9), (2_000_000_000, range(5, 10), 2.0, 1e9)):
        part = tmp_path / f"part{stamp}"
        writer = SummaryWriter(str(part))
        for i in steps:
            writer.add_scalar("Episode/success", value, i)
        writer.close()
        (src,) = part.glob("events.out.tfevents.*")
        fields = src.name.split(".")
        fields[3] = str(stamp)
        run.mkdir(exist_ok=True)
        dst = run / ".".join(fields)
        src.rename(dst)
        os.utime(dst, (mtime, mtime))
    steps, values, _ = curves.read_scalars(run)["Episode/success"]
    assert list(steps) == list(range(10)) and list(values) == [1.0] * 5 + [2.0] * 5


def test_compare_tables_each_run_at_one_iteration_against_hand_computed_means(tmp_path, capsys):
    """Two hand-written climbing runs, iterations 0-29, --at 19 --window 5 --last 25: run a's success is i/20
    (mean over 15-19: 17/20 = 0.85) and its level 0 until 11, then 1 (first moved at 12; mean 1 over 15-19); run b
    logs only from 10 (a fork), success 0.5 and level 0 throughout (not by 19). Neither logged falls ("-")."""
    from torch.utils.tensorboard import SummaryWriter  # noqa: PLC0415

    for name, first, success, level in (("a", 0, lambda i: i / 20, lambda i: float(i >= 12)),
                                        ("b", 10, lambda i: 0.5, lambda i: 0.0)):
        writer = SummaryWriter(str(tmp_path / name))
        for i in range(first, 30):
            writer.add_scalar("Episode/success", success(i), i)
            writer.add_scalar("Curriculum/level", level(i), i)
        writer.close()
    png = tmp_path / "cmp.png"
    runs = ["--run", f"a={tmp_path / 'a'}", "--run", f"b={tmp_path / 'b'}"]
    assert compare.main([*runs, "--out", str(png), "--at", "19", "--window", "5", "--last", "25"]) == 0
    assert png.stat().st_size > 10_000
    lines = capsys.readouterr().out.splitlines()
    header = [c.strip() for c in lines[1].strip("|").split("|")]
    rows = {cells[0]: dict(zip(header, cells)) for cells in
            ([c.strip() for c in line.strip("|").split("|")] for line in lines[3:5])}
    assert rows["a"]["iterations to"] == "19" and rows["b"]["iterations to"] == "19"
    assert rows["a"]["levels first moved (a world promoted)"] == "12"
    assert rows["b"]["levels first moved (a world promoted)"] == "not by 19"
    assert float(rows["a"]["success (3 m reached)"]) == pytest.approx(0.85)
    assert float(rows["b"]["success (3 m reached)"]) == pytest.approx(0.5)
    assert rows["a"]["curriculum level"] == "1" and rows["b"]["curriculum level"] == "0"
    assert rows["a"]["falls"] == "-"
    scalars = compare.crop(curves.read_scalars(tmp_path / "a"), 25)
    assert curves.last_iteration(scalars) == 25 and compare.first_promotion(scalars, 5) == 12
    with pytest.raises(UserError, match="logged no iteration up to it"):
        compare.main([*runs, "--out", str(png), "--at", "5"])  # b starts at 10
    with pytest.raises(UserError, match="each label once"):
        compare.main(["--run", f"a={tmp_path / 'a'}", "--run", f"a={tmp_path / 'b'}", "--out", str(png)])
    with pytest.raises(UserError, match="expected LABEL=PATH"):
        compare.main(["--run", str(tmp_path / "a"), "--out", str(png)])
    with pytest.raises(UserError, match="past --last"):
        compare.main([*runs, "--out", str(png), "--at", "26", "--last", "25"])
    (tmp_path / "b" / "config.json").write_text(json.dumps({"env": {"task": "walk"}}))
    with pytest.raises(UserError, match="different tasks"):
        compare.main([*runs, "--out", str(png)])


def test_climbing_evaluation_builds_the_training_boxes_when_asked(runs, monkeypatch):
    """--boxes asks the evaluation for its chimneys as the training's boxes (the walls as tiles), not as meshes;
    --wall-seeds and --first-wall-seed for the chimneys' seeds (default: seed 0 alone); in analysis.climb and in
    analysis.waist."""
    from kleiyn_newton import evaluation as ev
    from kleiyn_newton import training as tr

    built = []

    def record(*args, boxes, roughness, wall_seeds, first_wall_seed, **kwargs):
        built.append((roughness, boxes, wall_seeds, first_wall_seed))
        raise StopIteration  # nothing to simulate: only the request matters

    monkeypatch.setattr(ev, "climb_condition", record)
    for extra, request in (([], (False, 1, 0)), (["--boxes"], (True, 1, 0)),
                           (["--wall-seeds", "4", "--first-wall-seed", "45"], (False, 4, 45))):
        args = climb.build_parser().parse_args(["--checkpoint", "x", "--roughness", "0.03"] + extra)
        with pytest.raises(StopIteration):
            climb.evaluate(tr.find_checkpoint(runs / "waist"), args, "cpu")
        assert built.pop() == (0.03, *request)
        args = waist.build_parser().parse_args(["--waist", "x", "--no-waist", "y", "--roughness", "0.03"] + extra)
        with pytest.raises(StopIteration):
            waist.evaluate({"waist": tr.find_checkpoint(runs / "waist")}, args, "cpu")
        assert built.pop() == (0.03, *request)  # the waist ablation's chimneys alike


def test_curves_milestones_are_the_first_iterations_past_their_thresholds(tmp_path, capsys):
    """--milestones against hand-found crossings on hand-written events, iterations 0-19 and a window of 3: the
    level 0 to 9, 1 at 10-14, 9 from 15 (raw > 0 first at 10; its 3-iteration means 3.67, 6.33, 9 at 15-17: > 8
    first at 17); the full-weight share 0 to 11, 1 from 12 (means 1/3, 2/3 at 12, 13: > 0.5 first at 13)."""
    from torch.utils.tensorboard import SummaryWriter  # noqa: PLC0415

    def write(run, share_from, first_level=0.0):
        writer = SummaryWriter(str(run))
        for i in range(20):
            writer.add_scalar("Curriculum/level", first_level if i < 10 else 1.0 if i < 15 else 9.0, i)
            writer.add_scalar("Curriculum/full_weight_share", float(i >= share_from), i)
        writer.close()
        return run

    run = write(tmp_path / "run", share_from=12)
    assert curves.milestones(curves.read_scalars(run), window=3) == [
        ("levels first moved (a world promoted)", 10, False), ("half the worlds at full weight", 13, False),
        ("mean level past 8", 17, False)]
    forked = write(tmp_path / "forked", share_from=0, first_level=2.0)  # past both from its first iteration
    assert curves.milestones(curves.read_scalars(forked), window=3)[:2] == [
        ("levels first moved (a world promoted)", 0, True), ("half the worlds at full weight", 0, True)]
    never = write(tmp_path / "never", share_from=99)  # the share stays 0
    assert curves.main([str(never), "--out", str(tmp_path / "c.png"), "--milestones", "--window", "3"]) == 0
    assert curves.main([str(forked), "--out", str(tmp_path / "c.png"), "--milestones", "--window", "3"]) == 0
    out = capsys.readouterr().out
    assert "levels first moved (a world promoted): 10\n" in out
    assert "half the worlds at full weight: not by 19\n" in out
    assert "mean level past 8: 17\n" in out
    assert "levels first moved (a world promoted): already at 0, the first logged iteration\n" in out
    with pytest.raises(UserError, match="--window"):
        curves.main([str(run), "--out", str(tmp_path / "c.png"), "--milestones", "--window", "0"])
    (run / "config.json").write_text(json.dumps({"env": {"task": "walk"}}))
    with pytest.raises(UserError, match="only the climbing curriculum"):
        curves.main([str(run), "--out", str(tmp_path / "c.png"), "--milestones"])
