"""Configuration plumbing of train.py: overrides of any field, JSON round trips, checkpoint discovery."""

from __future__ import annotations

import dataclasses

import pytest

from kleiyn_newton import training as tr
from kleiyn_newton.cli import UserError
from kleiyn_newton.paths import RUN_CONFIG_FILE
from kleiyn_newton.tasks import make_config


def test_overrides_reach_any_field():
    env, train = make_config("climb"), tr.default_train_cfg("climb")
    tr.apply_overrides(env, train, [
        "env.sim.iterations=30", "env.curriculum.mode=schedule", "env.rewards.tracking_velocity=2",
        "env.randomization.foot_friction=(0.5,0.9)", "train.algorithm.learning_rate=3e-4",
        "train.actor.hidden_dims=[256,128]", "env.noise.enabled=false", "env.fixed_radius=0.26",
    ])
    assert env.sim.iterations == 30 and env.curriculum.mode == "schedule"
    assert env.rewards["tracking_velocity"] == 2.0 and isinstance(env.rewards["tracking_velocity"], float)
    assert env.randomization.foot_friction == (0.5, 0.9) and env.noise.enabled is False
    assert train["algorithm"]["learning_rate"] == 3e-4 and train["actor"]["hidden_dims"] == [256, 128]
    assert env.fixed_radius == 0.26
    for bad in ["env.nothing=1", "env.sim=3", "model.x=1", "env.sim.iterations", "train.algorithm.nope=1"]:
        with pytest.raises(UserError):
            tr.apply_overrides(env, train, [bad])


@pytest.mark.parametrize("task", ["climb", "walk"])
def test_config_round_trips_through_json(task, tmp_path):
    env, train = make_config(task, num_envs=7), tr.default_train_cfg(task)
    env.curriculum.promote_height = 1.7
    tr.save_config(tmp_path, env, train)
    back, train_back = tr.load_config(tmp_path)
    assert back == env and type(back) is type(env) and train_back == train
    assert dataclasses.asdict(back) == dataclasses.asdict(env)


def test_an_action_noise_floor_reaches_the_policy_and_older_runs_load_with_the_new_keys(tmp_path):
    """std_range clamps rsl-rl's noise from below however far its parameter shrinks; a run saved before the key
    existed loads with rsl-rl's own default range (what it trained with), so that --resume can set a floor."""
    import json

    import torch
    from rsl_rl.models import MLPModel

    env, train = make_config("climb"), tr.default_train_cfg("climb")
    tr.apply_overrides(env, train, ["train.actor.distribution_cfg.std_range=[0.2,1e6]"])
    cfg = {k: v for k, v in train["actor"].items() if k != "class_name"}
    obs = {"policy": torch.zeros(3, 4)}
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", 2, **cfg)
    with torch.no_grad():
        actor.distribution.std_param.fill_(0.01)
    actor(obs, stochastic_output=True)
    assert torch.allclose(actor.distribution.std, torch.full((3, 2), 0.2))

    tr.save_config(tmp_path, env, tr.default_train_cfg("climb"))
    path = tmp_path / RUN_CONFIG_FILE
    data = json.loads(path.read_text())
    del data["train"]["actor"]["distribution_cfg"]["std_range"]
    data["train"]["algorithm"]["entropy_coef"] = 0.001  # the run's own values stay
    path.write_text(json.dumps(data))
    _, back = tr.load_config(tmp_path)
    assert back["actor"]["distribution_cfg"]["std_range"] == [1e-6, 1e6]
    assert back["algorithm"]["entropy_coef"] == 0.001


def test_the_std_cap_is_a_linear_ramp_held_outside_and_bad_schedules_are_refused():
    import numpy as np
    import torch
    from rsl_rl.models import MLPModel

    schedule = (0.25, 0.05, 100, 300)
    for it in (0, 99, 100, 101, 180, 299, 300, 301, 10_000):
        assert tr.std_cap_at(schedule, it) == pytest.approx(np.interp(it, [100, 300], [0.25, 0.05]))
    for bad in [(0.2, 0.1, 5, 5), (0.2, 0.1, 9, 5), (0.0, 0.1, 0, 5), (0.2, -1, 0, 5), (0.2, 0.1, 0), "fast",
                (0.2, 0.1, 0.5, 5)]:
        with pytest.raises(UserError, match="std_cap_schedule"):
            tr.std_cap_at(bad, 3)
    # On rsl-rl's Gaussian, scalar and log parameterisations: the cap is what samples are drawn with.
    obs = {"policy": torch.zeros(2, 4)}
    for std_type in ("scalar", "log"):
        actor = MLPModel(obs, {"actor": ["policy"]}, "actor", 3, distribution_cfg={
            "class_name": "GaussianDistribution", "init_std": 1.0, "std_type": std_type, "std_range": [1e-3, 1e6]})
        tr.cap_action_std(actor, schedule, 200)
        actor(obs, stochastic_output=True)
        assert torch.allclose(actor.distribution.std, torch.full((2, 3), 0.15))


def test_runs_saved_before_the_box_terrain_keys_resume_on_what_they_trained_on(tmp_path):
    """The climbing task now trains on per-world boxes (4 slabs, 1 m tiles); a run whose config predates those keys
    ran on the chimney's meshes (and a box run before the slab key on 12 slabs), and resumes so."""
    import json

    env = make_config("climb")
    assert env.terrain_boxes and env.terrain_box_tile == 1.0 and env.terrain_box_arc_segments == 4
    tr.save_config(tmp_path, env, tr.default_train_cfg("climb"))
    path = tmp_path / RUN_CONFIG_FILE
    data = json.loads(path.read_text())
    for key in ("terrain_boxes", "terrain_box_tile", "terrain_box_arc_segments"):
        del data["env"][key]
    path.write_text(json.dumps(data))
    back, _ = tr.load_config(tmp_path)
    assert not back.terrain_boxes and back.terrain_box_tile == 0.0 and back.terrain_box_arc_segments == 12
    data["env"]["terrain_boxes"] = True  # GPU chunk 2's run: boxes, saved before the slab count was a key
    path.write_text(json.dumps(data))
    back, _ = tr.load_config(tmp_path)
    assert back.terrain_boxes and back.terrain_box_arc_segments == 12


def test_walking_runs_saved_before_the_heading_command_resume_drawing_their_yaw_rate(tmp_path):
    """New walking runs steer to a heading (heading_gain 0.5); a run whose config predates the key drew its yaw-rate
    command, and resumes so."""
    import json

    env = make_config("walk")
    assert env.heading_gain == 0.5 and make_config("climb").heading_gain == 0.0
    tr.save_config(tmp_path, env, tr.default_train_cfg("walk"))
    path = tmp_path / RUN_CONFIG_FILE
    data = json.loads(path.read_text())
    del data["env"]["heading_gain"]
    path.write_text(json.dumps(data))
    back, _ = tr.load_config(tmp_path)
    assert back.heading_gain == 0.0


def test_episode_means_of_steps_with_no_finished_episode_are_dropped():
    """rsl-rl averages each key over the iteration's steps: steps whose means cover no episode must not count as
    zeros (the curves showed a drop to 0 m after every resume)."""
    import torch

    from kleiyn_newton.env import EPISODES_LOGGED

    def step(n, height):
        return {EPISODES_LOGGED: torch.tensor(float(n)), "Episode/max_height": torch.tensor(height),
                "Episode_Reward/base_height": torch.tensor(-height), "Curriculum/level": torch.tensor(2.0)}

    logs = [step(0, 0.0), step(0, 0.0), step(3, 0.6), step(5, 0.8)]
    tr.drop_empty_episode_means(logs)
    heights = [float(e["Episode/max_height"]) for e in logs if "Episode/max_height" in e]
    assert heights == pytest.approx([0.6, 0.8])
    assert sum("Episode_Reward/base_height" in e for e in logs) == 2
    assert all(float(e["Curriculum/level"]) == 2.0 for e in logs)  # not an episode mean: kept at every step
    assert not any(EPISODES_LOGGED in e for e in logs)


def test_find_checkpoint_picks_the_latest(tmp_path):
    for it in (0, 5, 12, 100):
        (tmp_path / f"model_{it}.pt").write_bytes(b"")
    assert tr.find_checkpoint(tmp_path).name == "model_100.pt"
    with pytest.raises(UserError, match="not found"):
        tr.find_checkpoint(tmp_path / "missing.pt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UserError, match="no checkpoint"):
        tr.find_checkpoint(tmp_path / "empty")


def test_a_waist_checkpoint_resumed_without_the_waist_keeps_every_other_joints_action():
    """drop_locked_actions against the full network itself: the locked-waist actor's outputs are the 13-joint
    actor's with the waist's entry removed, for the same (13-slot) observations, and the Adam moments of the kept
    rows are the full ones' rows."""
    import numpy as np
    import torch

    torch.manual_seed(0)
    obs, hidden, joints, waist = 33, (16, 8), 13, 6  # the spec's joint order: waist is slot 6

    def mlp(outputs):
        sizes = (obs, *hidden)
        layers = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            layers += [torch.nn.Linear(a, b), torch.nn.ELU()]
        return torch.nn.Sequential(*layers, torch.nn.Linear(sizes[-1], outputs))

    full = mlp(joints)
    std = torch.nn.Parameter(torch.rand(joints) + 0.1)
    critic = torch.nn.Linear(obs + 58, 1)
    params = [*full.parameters(), std, *critic.parameters()]
    opt = torch.optim.Adam(params, lr=1e-3)
    x = torch.randn(5, obs)
    (full(x).square().sum() + std.sum() + critic(torch.randn(5, obs + 58)).sum()).backward()
    opt.step()
    actor_state = {f"mlp.{k}": v for k, v in full.state_dict().items()}
    actor_state["distribution.std_param"] = std.detach().clone()
    actor_state["obs_normalizer._mean"] = torch.zeros(1, obs)
    data = {"actor_state_dict": actor_state, "critic_state_dict": critic.state_dict(),
            "optimizer_state_dict": opt.state_dict(), "iter": 7}
    locked = tuple(range(waist)) + (-1,) + tuple(range(waist, joints - 1))  # RobotIndex.spec_joint_dof, no waist

    out = tr.drop_locked_actions(data, locked)

    small = mlp(joints - 1)
    small.load_state_dict({k[4:]: v for k, v in out["actor_state_dict"].items() if k.startswith("mlp.")})
    with torch.no_grad():
        expected = np.delete(full(x).numpy(), waist, axis=1)
        np.testing.assert_allclose(small(x).numpy(), expected, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(out["actor_state_dict"]["distribution.std_param"].numpy(),
                                  np.delete(std.detach().numpy(), waist))
    assert out["actor_state_dict"]["obs_normalizer._mean"].shape == (1, obs)  # inputs unchanged
    assert out["critic_state_dict"] is data["critic_state_dict"]
    last_w, last_b = len(params) - 5, len(params) - 4  # the actor's last layer, then std, then the critic's two
    for i, shape in ((last_w, (joints - 1, hidden[-1])), (last_b, (joints - 1,)), (last_b + 1, (joints - 1,))):
        for moment in ("exp_avg", "exp_avg_sq"):
            got = out["optimizer_state_dict"]["state"][i][moment]
            assert tuple(got.shape) == shape
            np.testing.assert_array_equal(got.numpy(), np.delete(data["optimizer_state_dict"]["state"][i][moment]
                                                                 .numpy(), waist, axis=0))
    assert data["actor_state_dict"]["distribution.std_param"].shape == (joints,)  # the input is left as it was
    with pytest.raises(UserError, match="actions"):
        tr.drop_locked_actions(data, locked[:-1])


def test_config_changes_lists_every_changed_leaf():
    before = {"env": {"num_envs": 2048, "rewards": {"collision": -1.0}, "fixed_radius": 0.3}, "train": {"seed": 0}}
    after = {"env": {"num_envs": 2048, "rewards": {"collision": -1.0, "stumble": -1.0}, "fixed_radius": 0.32},
             "train": {"seed": 0}}
    assert tr.config_changes(before, after) == ["env.fixed_radius: 0.3 -> 0.32", "env.rewards.stumble: None -> -1.0"]
    assert tr.config_changes(before, before) == []
    # config.json's lists against the live config's tuples: the same value (GPU chunk 14's resumes noted them)
    saved = {"train": {"std_cap_schedule": [0.5, 0.05, 1710, 2310], "range": [[0.2, 0.3]]}}
    live = {"train": {"std_cap_schedule": (0.5, 0.05, 1710, 2310), "range": ((0.2, 0.3),)}}
    assert tr.config_changes(saved, live) == []
    assert tr.config_changes(saved, {"train": {**live["train"], "range": ((0.2, 0.4),)}}) == \
        ["train.range: [[0.2, 0.3]] -> ((0.2, 0.4),)"]
