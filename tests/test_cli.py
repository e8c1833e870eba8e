"""train.py and play.py end to end on the CPU (tiny runs), resume, export, and one-line errors on bad input."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import play  # noqa: E402
import train  # noqa: E402


def _scalar_tags(run_dir: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = set()
    for events in run_dir.glob("events.out.tfevents.*"):
        acc = EventAccumulator(str(events))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    return tags


STD_CAP_SCHEDULE = [0.8, 0.3, 1, 3]  # std 0.8 up to iteration 1, then down to 0.3 at iteration 3


def _std_cap_reference(iteration):
    std_from, std_to, it_from, it_to = STD_CAP_SCHEDULE
    return float(np.interp(iteration, [it_from, it_to], [std_from, std_to]))


@pytest.fixture(scope="module", params=["climb", "walk"])
def trained(request, tmp_path_factory):
    """A 2-iteration run of 8 worlds, then resumed for 2 more. Episodes time out after 0.4 s (20 steps, inside the
    first iteration's 24), so the Episode/ means are logged whether or not an untrained policy happens to fall. The
    action std is capped on STD_CAP_SCHEDULE (below the initial std of 1, so the cap is the std)."""
    task = request.param
    logdir = tmp_path_factory.mktemp(f"runs_{task}")
    assert train.main(["--task", task, "--num-envs", "8", "--max-iterations", "2", "--device", "cpu",
                       "--logdir", str(logdir), "--run-name", "r", "--set", "env.episode_length_s=0.4",
                       f"train.std_cap_schedule={STD_CAP_SCHEDULE}"]) == 0
    run = logdir / task / "r"
    first = sorted(run.glob("model_*.pt"))
    assert train.main(["--resume", str(run), "--max-iterations", "2", "--device", "cpu"]) == 0
    return task, run, first


def test_train_writes_checkpoints_config_and_events(trained):
    task, run, first = trained
    assert [p.name for p in first] == ["model_0.pt", "model_1.pt"]
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["env"]["task"] == task and cfg["env"]["num_envs"] == 8
    assert cfg["train"]["actor"]["hidden_dims"] == [512, 256, 128]
    assert cfg["processes"] == 1 and cfg["devices"] == ["cpu"]  # analysis.scaling's K and card names
    tags = _scalar_tags(run)
    assert {"Perf/total_fps", "Loss/learning_rate", "Curriculum/level", "Episode/success"} <= tags
    assert any(t.startswith("Episode_Reward/") for t in tags)
    assert not list(run.glob("*.tmp"))  # atomic writes leave nothing half-written


def test_resume_advances_the_iteration_count(trained):
    _, run, first = trained
    ckpts = sorted(run.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    assert ckpts[-1].name == "model_3.pt"  # iterations 2 and 3 after 0 and 1
    resumed = torch.load(ckpts[-1], weights_only=False)
    assert resumed["iter"] == 3 and "optimizer_state_dict" in resumed
    original = torch.load(first[-1], weights_only=False)
    assert resumed["infos"]["kleiyn"]["task"] == original["infos"]["kleiyn"]["task"]
    # The normaliser kept learning from where it was (its sample count only grows).
    count = lambda d: float(d["actor_state_dict"]["obs_normalizer.count"])  # noqa: E731
    assert count(resumed) > count(original)
    # The environment's step counter went on from the first chunk's (curriculum schedule, penalty ramp).
    assert resumed["env_state"]["global_step"] > original["env_state"]["global_step"] > 0


def test_the_action_std_follows_its_cap_schedule_across_the_resume(trained):
    """train.std_cap_schedule: the std that rsl-rl logs at each iteration (its last PPO update's) is the schedule's
    cap, a linear ramp (numpy's interp as the reference), in the first chunk and after the resume alike."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _, run, _ = trained
    logged = {}
    for events in run.glob("events.out.tfevents.*"):
        acc = EventAccumulator(str(events))
        acc.Reload()
        logged |= {e.step: e.value for e in acc.Scalars("Policy/mean_std")}
    assert sorted(logged) == [0, 1, 2, 3]
    for it, std in logged.items():
        assert std == pytest.approx(_std_cap_reference(it), rel=1e-6), it


def test_an_iteration_budget_counts_the_iterations_of_every_chunk(trained, tmp_path, capsys):
    """train.iteration_budget=5 on the 4-iteration run (0-3): a resume asking for 10 more trains one (iteration 4),
    and the next resume trains none and exits 0."""
    task, run, _ = trained
    if task != "climb":
        pytest.skip("the budget is train.py's, not a task's: one task is enough")
    budget = ["--max-iterations", "10", "--device", "cpu", "--set", "train.iteration_budget=5"]
    assert train.main(["--resume", str(run), "--logdir", str(tmp_path), "--run-name", "b", *budget]) == 0
    arm = tmp_path / "climb" / "b"
    assert [p.name for p in arm.glob("model_*.pt")] == ["model_4.pt"]
    assert torch.load(arm / "model_4.pt", weights_only=False)["iter"] == 4
    capsys.readouterr()
    assert train.main(["--resume", str(arm), *budget]) == 0
    assert "nothing to train" in capsys.readouterr().out
    assert [p.name for p in arm.glob("model_*.pt")] == ["model_4.pt"]


def test_play_writes_metrics_plots_recording_and_a_matching_export(trained, tmp_path):
    task, run, _ = trained
    out = tmp_path / "play"
    argv = ["--checkpoint", str(run), "--num-envs", "2", "--duration", "0.4", "--device", "cpu",
            "--out", str(out), "--metrics-json", str(tmp_path / "m.json"), "--export", "onnx",
            "--set", "env.sim.iterations=10"]  # evaluated under another solver cap than it trained with
    if task == "climb":
        argv += ["--wall-width", "0.9", "--vz", "0.3", "0.5", "--wall-seeds", "2"]  # each episode its own wall
    else:
        argv += ["--vx", "0.5"]
    assert play.main(argv) == 0
    metrics = json.loads((tmp_path / "m.json").read_text())
    from kleiyn_newton import robot

    load = metrics[0]["joint_load"]  # every motor's load, the hardest-working one named
    assert list(load) == list(robot.JOINT_NAMES) and metrics[0]["hardest_joint"] in load
    assert all(0 <= j["mean_nm"] <= j["peak_nm"] and 0 <= j["share_at_peak"] <= 1 for j in load.values())
    if task == "climb":
        assert [m["vz_ref_mps"] for m in metrics] == [0.3, 0.5]
        for key in ("max_height_m", "time_to_3m_s", "mean_climb_speed_mps", "tracking_score", "success_rate",
                    "falls"):
            assert key in metrics[0]
        assert (out / "climb.png").stat().st_size > 10_000
    else:
        assert "velocity_tracking_error_mps" in metrics[0]
        assert (out / "walk.png").stat().st_size > 10_000
        # Over stairs: the stairs' metrics beside the walking ones, z(t) under v_x(t) in the plot.
        stairs = tmp_path / "stairs"
        assert play.main(["--checkpoint", str(run), "--num-envs", "2", "--duration", "0.4", "--device", "cpu",
                          "--out", str(stairs), "--vx", "0.5", "--ground", "stairs_down", "--step-height", "0.12",
                          "--no-record"]) == 0
        (m,) = json.loads((stairs / "metrics.json").read_text())
        assert m["ground"] == "stairs_down" and m["step_height_m"] == 0.12
        assert m["steps_crossed"] >= 0 and 0 <= m["stairs_success_rate"] <= 1
        assert (stairs / "walk.png").stat().st_size > (out / "walk.png").stat().st_size  # two panels
    usd = out / "rollout.usda"
    assert usd.is_file()
    from pxr import Usd

    stage = Usd.Stage.Open(str(usd))
    assert stage.GetEndTimeCode() > stage.GetStartTimeCode()  # animated
    # The ONNX actor (one file, any batch size) gives the torch actor's actions.
    onnx_path = out / "policy.onnx"
    assert [p.name for p in out.iterdir() if p.name.startswith("policy")] == ["policy.onnx"]
    ort = pytest.importorskip("onnxruntime")
    from kleiyn_newton import evaluation as ev
    from kleiyn_newton import training as tr
    from kleiyn_newton.env import KleiynEnv

    env_cfg, train_cfg = tr.load_config(run)
    env_cfg.num_envs = 3
    env = KleiynEnv(env_cfg, "cpu")
    runner, policy = ev.load_policy(tr.find_checkpoint(run), env, train_cfg)
    obs = env.get_observations()
    obs["policy"] = obs["policy"] + torch.randn_like(obs["policy"])
    with torch.inference_mode():
        expected = policy(obs).numpy()
    session = ort.InferenceSession(str(onnx_path))
    got = session.run(["actions"], {"obs": obs["policy"].numpy().astype(np.float32)})[0]
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=1e-5)
    # TorchScript too.
    jit = torch.jit.load(str(ev.export_policy(runner, "jit", tmp_path / "policy.pt")))
    np.testing.assert_allclose(jit(obs["policy"]).detach().numpy(), expected, atol=1e-5, rtol=1e-5)
    # play.py --stochastic: actions drawn around that mean with the checkpoint's own action std (as in training).
    _, sampler = ev.load_policy(tr.find_checkpoint(run), env, train_cfg, stochastic=True)
    torch.manual_seed(0)  # the draws' own seed: a 4-sigma outlier among 39 std estimates is rare, not impossible
    with torch.inference_mode():
        draws = np.stack([sampler(obs).numpy() for _ in range(2000)])  # draws x worlds x actions
    checkpoint = torch.load(tr.find_checkpoint(run), weights_only=False)
    saved = checkpoint["actor_state_dict"]["distribution.std_param"]
    lo, hi = train_cfg["actor"]["distribution_cfg"]["std_range"]
    std = np.clip(saved.numpy(), lo, min(hi, _std_cap_reference(checkpoint["iter"])))  # the run's last cap
    assert std.max() < 0.5  # the cap, not the parameter (1.0)
    dev = draws - expected[None]
    np.testing.assert_allclose(dev.mean(axis=0), 0.0, atol=5 * std.max() / np.sqrt(len(draws)))
    np.testing.assert_allclose(dev.std(axis=0), np.broadcast_to(std, dev.shape[1:]), rtol=0.1)  # 6 sigma
    # An evaluation with sampled actions repeats: load_policy seeds the draws with the environment's seed, whatever
    # drew from torch's generator before (the r-sweep's arms in one command, GPU chunk 14's docs).
    with torch.inference_mode():
        first = ev.load_policy(tr.find_checkpoint(run), env, train_cfg, stochastic=True)[1](obs)
        torch.rand(7)
        sampler = ev.load_policy(tr.find_checkpoint(run), env, train_cfg, stochastic=True)[1]
        assert torch.equal(sampler(obs), first) and not torch.equal(sampler(obs), first)


def _cli(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO / script), *args], cwd=REPO, capture_output=True, text=True,
                          timeout=600)


def _one_line_error(proc: subprocess.CompletedProcess, pattern: str):
    assert proc.returncode != 0
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr and pattern in lines[0], lines


def test_bad_input_gets_one_line_errors(trained, tmp_path):
    task, run, _ = trained
    _one_line_error(_cli("train.py", "--task", "swim"), "invalid choice")
    _one_line_error(_cli("train.py", "--num-envs", "0"), "--num-envs")
    _one_line_error(_cli("train.py", "--num-envs", "-3"), "--num-envs")
    _one_line_error(_cli("train.py", "--time-limit", "0"), "--time-limit")
    _one_line_error(_cli("train.py", "--set", "train.std_cap_schedule=[0.2,0.1,10,5]"), "std_cap_schedule")
    _one_line_error(_cli("train.py", "--set", "train.iteration_budget=0"), "iteration_budget")
    _one_line_error(_cli("play.py", "--checkpoint", str(tmp_path / "nope.pt")), "not found")
    broken = tmp_path / "broken" / "model_5.pt"
    broken.parent.mkdir()
    broken.write_bytes(b"this is not a checkpoint")
    (broken.parent / "config.json").write_text((run / "config.json").read_text())
    _one_line_error(_cli("play.py", "--checkpoint", str(broken)), "cannot read checkpoint")
    _one_line_error(_cli("play.py", "--checkpoint", str(run), "--wall-width", "0.3"), "wall-width")
    _one_line_error(_cli("play.py", "--checkpoint", str(run), "--num-envs", "0"), "--num-envs")
    _one_line_error(_cli("play.py", "--checkpoint", str(run), "--radius", "-0.1"), "--radius")
    _one_line_error(_cli("play.py", "--checkpoint", str(run), "--roughness", "0.5"), "--roughness")
    _one_line_error(_cli("play.py", "--checkpoint", str(run), "--set", "train.algorithm.gamma=0.9"), "env.<field>")
    _one_line_error(_cli("play.py", "--checkpoint", str(run), "--braced-starts", "1.5"), "--braced-starts")
    _one_line_error(_cli("play.py", "--checkpoint", str(run), "--set", "env.braced_start_share=1.0"), "--braced-starts")
    _one_line_error(_cli("play.py", "--checkpoint", str(run), "--step-height", "0.4"), "--step-height")
    if task == "climb":
        _one_line_error(_cli("play.py", "--checkpoint", str(run), "--ground", "stairs_up"), "--ground")
        _one_line_error(_cli("play.py", "--checkpoint", str(run), "--num-envs", "6", "--wall-seeds", "4"),
                        "--wall-seeds")
    else:
        _one_line_error(_cli("play.py", "--checkpoint", str(run), "--boxes"), "--boxes")
        _one_line_error(_cli("play.py", "--checkpoint", str(run), "--wall-seeds", "2"), "--wall-seeds")
    _one_line_error(_cli("train.py", "--resume", str(tmp_path / "missing")), "not found")
    if task == "climb":
        # Locking a waist run's waist makes another run: it may not write into the waist run's directory.
        before = (run / "config.json").read_text()
        _one_line_error(_cli("train.py", "--resume", str(run), "--no-waist", "--device", "cpu"), "--run-name")
        assert (run / "config.json").read_text() == before
    if task == "walk":
        # A walking policy (35 actor inputs) cannot drive the climbing task (33): refused before any rollout.
        other = tmp_path / "mismatch"
        other.mkdir()
        (other / "model_1.pt").write_bytes((run / "model_1.pt").read_bytes())
        cfg = json.loads((run / "config.json").read_text())
        climb = json.loads(json.dumps(cfg))
        from kleiyn_newton.tasks import make_config
        from kleiyn_newton.training import env_config_to_dict

        climb["env"] = env_config_to_dict(make_config("climb", num_envs=2))
        (other / "config.json").write_text(json.dumps(climb))
        _one_line_error(_cli("play.py", "--checkpoint", str(other), "--num-envs", "1", "--duration", "0.1",
                             "--device", "cpu", "--out", str(tmp_path / "o")), "observations of size 35")
    # An existing run directory is never overwritten.
    _one_line_error(_cli("train.py", "--task", task, "--logdir", str(run.parent.parent), "--run-name", "r"), "exists")


def test_time_limit_stops_after_one_iteration_with_a_resumable_checkpoint(trained, capsys):
    """Runs last in the module: it extends the fixture's run by one iteration."""
    _, run, _ = trained
    before = {p.name for p in run.glob("model_*.pt")}
    assert train.main(["--resume", str(run), "--max-iterations", "50", "--device", "cpu",
                       "--time-limit", "1e-4"]) == 0
    assert {p.name for p in run.glob("model_*.pt")} - before == {"model_4.pt"}  # iteration 4 only, not 50
    assert "time limit reached" in capsys.readouterr().out
    assert torch.load(run / "model_4.pt", weights_only=False)["iter"] == 4


def test_evaluation_uses_the_specified_walls_whatever_the_training_terrain(tmp_path):
    """play.py's episodes run on the chimney as specified (meshes, roughness included), with fixed commands and no
    curriculum moves, also for a policy trained on the per-world box form of the grid."""
    from kleiyn_newton.evaluation import eval_config
    from kleiyn_newton.tasks import make_config

    trained_on = make_config("climb", terrain_boxes=True, fixed_radius=0.26, braced_start_share=0.25, wall_seeds=4,
                             wall_widths=(0.8, 0.9))
    cfg = eval_config(trained_on, num_envs=3, duration=4.0, terrain="/tmp/cell.usdc", commands={"vz": (0.5, 0.5)})
    assert not cfg.terrain_boxes and cfg.fixed_radius is None and cfg.terrain == "/tmp/cell.usdc"
    assert cfg.wall_seeds == 1 and cfg.wall_widths is None  # the chimney's own cells, not the training grid's
    # climbs from the floor, whatever share of braced starts the policy trained with, unless asked (--braced-starts)
    assert cfg.braced_start_share == 0.0
    assert eval_config(trained_on, num_envs=3, duration=4.0, terrain="/tmp/cell.usdc", commands={"vz": (0.5, 0.5)},
                       braced_starts=1.0).braced_start_share == 1.0
    assert cfg.curriculum.mode == "fixed" and cfg.commands == {"vz": (0.5, 0.5)} and cfg.num_envs == 3
    assert cfg.command_resample_s > cfg.episode_length_s == 4.0
    assert trained_on.terrain_boxes  # the training config itself is left as it was
    # play.py --boxes: the chimney as the training's boxes instead (what the policy met in training).
    assert eval_config(trained_on, num_envs=3, duration=4.0, terrain="/tmp/cell.usdc", commands={"vz": (0.5, 0.5)},
                       boxes=True).terrain_boxes
    # play.py --radius / --roughness: the chimney's arc and walls as asked (e.g. the curriculum's first level).
    from kleiyn_newton.assets.terrain import read_cell_table
    from kleiyn_newton.evaluation import chimney_terrain

    t = read_cell_table(chimney_terrain(0.9, radius=0.3, roughness=0.0, cache=tmp_path))
    assert (t.params["width"][0], t.params["radius"][0], t.params["roughness"][0]) == pytest.approx((0.9, 0.3, 0.0))
    # analysis.climb --wall-seeds: the same chimney once per roughness seed, side by side
    path = chimney_terrain(0.9, roughness=0.03, seeds=(0, 1, 2), cache=tmp_path)
    t = read_cell_table(path)
    assert (t.num_levels, t.num_columns) == (1, 3) and list(t.params["seed"]) == [0, 1, 2]
    assert np.allclose(t.params["width"], 0.9) and np.allclose(t.params["roughness"], 0.03)
    assert path != chimney_terrain(0.9, roughness=0.03, cache=tmp_path)  # seed 0 alone is another file


def _tensors(tree) -> list[torch.Tensor]:
    """The tensors of a nested state dict, in a fixed order."""
    if isinstance(tree, torch.Tensor):
        return [tree]
    if isinstance(tree, dict):
        return [t for k in sorted(tree, key=str) for t in _tensors(tree[k])]
    if isinstance(tree, (list, tuple)):
        return [t for v in tree for t in _tensors(v)]
    return []


def test_torchrun_ranks_train_their_own_worlds_in_step_and_only_rank_0_writes(tmp_path):
    """The multi-GPU path of issue 9, on two CPU processes (gloo in place of NCCL): each rank steps its own worlds
    (another seed), rsl-rl keeps the ranks' networks and normalisers identical, and only rank 0 logs and saves."""
    dump = tmp_path / "dump"
    dump.mkdir()
    proc = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
         str(REPO / "tests" / "torchrun_worker.py"), str(dump), "--task", "walk", "--num-envs", "4",
         "--max-iterations", "2", "--device", "cpu", "--logdir", str(tmp_path / "logs"), "--run-name", "d"],
        cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    ranks = [torch.load(dump / f"rank{r}.pt", weights_only=False) for r in (0, 1)]
    assert all(r["world_size"] == 2 for r in ranks)
    # different worlds: the privileged observations (friction, masses, positions) of the two ranks differ ...
    assert not torch.allclose(ranks[0]["critic_obs"], ranks[1]["critic_obs"])
    # ... yet after two PPO updates on them the networks, normalisers and optimiser agree exactly
    for key in ("actor_state_dict", "critic_state_dict", "optimizer_state_dict"):
        a, b = _tensors(ranks[0]["alg"][key]), _tensors(ranks[1]["alg"][key])
        assert len(a) > 0 and all(torch.equal(x, y) for x, y in zip(a, b, strict=True)), key
    run = tmp_path / "logs" / "walk" / "d"
    assert sorted(p.name for p in run.glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    assert len(list(run.glob("events.out.tfevents.*"))) == 1  # one writer: rank 0's
    assert sum(line.startswith("it ") for line in proc.stdout.splitlines()) == 2  # rank 0's summary lines only


def test_sigterm_ends_the_run_after_an_iteration_with_a_resumable_checkpoint(tmp_path):
    """A job scheduler's stop (SIGTERM) is not a kill between two saves: the run finishes its iteration, saves it
    as the time limit does (a checkpoint --resume reads: the time-limit test above) and exits with 143."""
    proc = subprocess.Popen([sys.executable, str(REPO / "train.py"), "--task", "climb", "--num-envs", "4",
                             "--max-iterations", "1000", "--save-interval", "1000", "--device", "cpu",
                             "--logdir", str(tmp_path), "--run-name", "r", "--set", "env.episode_length_s=0.4"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = []
    for line in proc.stdout:  # at the second iteration's line: the only save so far is the interval's model_0
        out.append(line)
        if line.startswith("it     2/"):
            proc.send_signal(signal.SIGTERM)
            break
    out.append(proc.communicate(timeout=300)[0])
    assert proc.returncode == 143, "".join(out)
    saved = sorted(tmp_path.glob("climb/r/model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    # model_0 (the save interval's, after iteration 0) and the stopping iteration's (the second's, as the signal
    # can come before its line's check, or a later one's), which no save interval would have written
    assert saved[0].name == "model_0.pt" and 1 <= int(saved[-1].stem.split("_")[1]) < 1000, saved
    assert torch.load(saved[-1], weights_only=False)["iter"] == int(saved[-1].stem.split("_")[1])
    assert f"terminated (SIGTERM): saved {saved[-1]}" in "".join(out)
