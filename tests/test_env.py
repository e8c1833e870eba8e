"""The environments on the CPU device: reward terms against numpy re-implementations of the paper's formulas,
observation layout and content against Newton's state, masked resets, curriculum, randomisation, NaN handling,
rollouts, zero-copy views, and graph replay against eager launches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
import warp as wp

from kleiyn_newton import robot
from kleiyn_newton import terrain as T
from kleiyn_newton.assets.terrain import read_cell_table, write_terrain_usd
from kleiyn_newton.env import CRITIC_LAYOUT, EPISODES_LOGGED, KleiynEnv, cell_box_table, policy_layout
from kleiyn_newton.kernels import control as kc
from kleiyn_newton.kernels import rewards as kw
from kleiyn_newton.kernels.rewards import CONTACT_BODIES, PENALIZED
from kleiyn_newton.tasks import make_config
from kleiyn_newton.tasks.climb import CLIMB_REWARDS
from kleiyn_newton.world import SimConfig
from reference import quat_rotate

N = 4


@pytest.fixture(scope="session")
def small_climb_terrain(tmp_path_factory):
    """Three levels of two widths with 2 m walls: the curriculum's structure at a CPU-friendly size."""
    cfg = T.ClimbGridConfig(levels=3, widths=(0.9, 1.1), length=2.0, spacing=(2.8, 3.0))
    return write_terrain_usd(T.chimney_grid(cfg), tmp_path_factory.mktemp("terrain") / "climb_small.usdc")


def climb_config(terrain, **kw):
    return make_config("climb", num_envs=N, terrain=str(terrain), **kw)


@pytest.fixture(scope="session")
def climb_env(small_climb_terrain):
    return KleiynEnv(climb_config(small_climb_terrain), "cpu")


@pytest.fixture(scope="session")
def walk_env():
    return KleiynEnv(make_config("walk", num_envs=N), "cpu")


# ---------------------------------------------------------------------------------------------------------------------
# Reward terms
# ---------------------------------------------------------------------------------------------------------------------


def f_paper(x, sigma):
    return np.exp(-(x**2) / sigma) - 0.6 * x**2


def climb_terms_numpy(s, env):
    """The paper's reward table, term by term, from the same random state."""
    slots = [robot.SPEC.joint(n) for n in robot.JOINT_NAMES]
    lo = np.array([j.lower for j in slots])
    hi = np.array([j.upper for j in slots])
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    speed = np.array([j.motor.no_load_speed for j in slots])
    peak = np.array([j.motor.peak_torque for j in slots])
    rated = np.array([j.motor.rated_torque for j in slots])
    excess = lambda x, a, b: np.linalg.norm(x - np.clip(x, a, b), axis=1)  # noqa: E731
    p, v, g = s["base_pos"], s["base_vel"], s["gravity_b"]
    collars = [robot.JOINT_NAMES.index(f"{leg}_collar") for leg in robot.LEGS]
    cfg = env.cfg
    return {
        "tracking_velocity": f_paper((v[:, 2] - s["command"][:, 0]) ** 2 + v[:, 0] ** 2, 0.01),
        "collision": (np.linalg.norm(s["contact"][:, :PENALIZED], axis=2) > 0.1).sum(1),
        "climb_high": (p[:, 2] > 3.0).astype(float),
        "termination": s["fell"].astype(float),
        "orientation": g[:, 0] ** 2 + g[:, 1] ** 2,
        "rated_torques": ((s["torque"] / rated) ** 2).sum(1),
        "dof_acc": (s["joint_acc"] ** 2).sum(1),
        "dof_vel": (s["joint_vel"] ** 2).sum(1),
        "dof_pos_limits": excess(s["joint_pos"], mid - 0.8 * half, mid + 0.8 * half),
        "dof_vel_limits": excess(s["joint_vel"], -0.6 * speed, 0.6 * speed),
        "torque_limits": excess(s["torque"], -0.8 * peak, 0.8 * peak),
        "center": p[:, 1] ** 2,
        "yaw": s["yaw"] ** 2,
        "collar_angles": (s["joint_pos"][:, collars] ** 2).sum(1),
        "low_foot": np.log(np.maximum(s["foot_z"], 1e-3) / cfg.low_foot_height).sum(1),
        "base_height": (p[:, 2] - 0.6) + 9.0 * np.minimum(p[:, 2] - 0.6, 0.0),
    }


def random_state(env, seed):
    rng = np.random.default_rng(seed)
    n = env.num_envs
    s = {
        "base_pos": rng.uniform([-0.5, -0.5, 0.0], [0.5, 0.5, 3.5], (n, 3)),
        "base_vel": rng.normal(0, 0.5, (n, 3)),
        "gravity_b": rng.normal(0, 0.5, (n, 3)),
        "yaw": rng.uniform(-np.pi, np.pi, n),
        "joint_pos": rng.uniform(-3.0, 3.0, (n, 13)),
        "joint_vel": rng.normal(0, 12.0, (n, 13)),
        "joint_acc": rng.normal(0, 300.0, (n, 13)),
        "torque": rng.normal(0, 20.0, (n, 13)),
        "foot_z": rng.uniform(-0.05, 0.5, (n, 4)),
        "contact": rng.normal(0, 1.0, (n, CONTACT_BODIES, 3)) * rng.integers(0, 2, (n, CONTACT_BODIES, 1)),
        "command": np.c_[rng.uniform(0, 0.6, n), np.zeros((n, 2))],
        "fell": rng.integers(0, 2, n),
    }
    # Edge cases: a foot exactly on / below the floor, joints exactly at their soft limits, torque exactly 80 %.
    s["foot_z"][0] = [0.0, -0.02, 1e-4, 0.2]
    slots = [robot.SPEC.joint(n) for n in robot.JOINT_NAMES]
    lo = np.array([j.lower for j in slots])
    hi = np.array([j.upper for j in slots])
    s["joint_pos"][1] = (lo + hi) / 2 + 0.8 * (hi - lo) / 2
    s["torque"][1] = 0.8 * np.array([j.motor.peak_torque for j in slots])
    s["base_pos"][2, 2] = 3.0  # exactly at the success height: not "above" it
    return s


def load_state(env, s):
    b = env.buf
    for name in ("base_pos", "base_vel", "gravity_b"):
        getattr(b, name).assign(s[name].astype(np.float32))
    for name in ("yaw", "joint_pos", "joint_vel", "joint_acc", "torque", "foot_z", "command"):
        getattr(b, name).assign(s[name].astype(np.float32))
    b.fell.assign(s["fell"].astype(np.int32))
    b.invalid.zero_()
    contact = wp.array(s["contact"].reshape(-1, 3).astype(np.float32), dtype=wp.vec3, device="cpu")
    return contact


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_climb_reward_terms_match_the_paper(climb_env, seed):
    env = climb_env
    s = random_state(env, seed)
    env.buf.episode_sums.zero_()
    env._rewards(load_state(env, s))
    raw = env.buf.raw.numpy()
    ref = climb_terms_numpy(s, env)
    assert list(ref) == list(env.terms)
    for k, name in enumerate(env.terms):
        np.testing.assert_allclose(raw[:, k], ref[name], rtol=2e-4, atol=1e-5, err_msg=name)
    # Edge cases computed as the formula says.
    assert raw[1, env.terms.index("dof_pos_limits")] == pytest.approx(0.0, abs=1e-5)
    assert raw[1, env.terms.index("torque_limits")] == pytest.approx(0.0, abs=1e-4)
    assert raw[2, env.terms.index("climb_high")] == 0.0
    assert np.isfinite(raw).all()
    # Weighted by the paper's weights times the control period; the reward is their sum; episode sums accumulate.
    w = np.array([CLIMB_REWARDS[n] for n in env.terms]) * env.step_dt
    np.testing.assert_allclose(env.buf.weighted.numpy(), raw * w, rtol=1e-5, atol=1e-7)
    # legged_gym's only_positive_rewards: the sum without termination clipped at zero, then termination added.
    term = (raw * w)[:, env.terms.index("termination")]
    total = (raw * w).sum(1)
    assert env.cfg.only_positive_rewards and (total - term < 0).any()  # the clip acts on these random states
    np.testing.assert_allclose(env.buf.reward.numpy(), np.maximum(total - term, 0.0) + term, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(env.buf.episode_sums.numpy(), raw * w, rtol=1e-5, atol=1e-7)  # terms unclipped
    env.cfg.only_positive_rewards = False
    try:
        env._rewards(load_state(env, s))
        np.testing.assert_allclose(env.buf.reward.numpy(), total, rtol=1e-4, atol=1e-6)
    finally:
        env.cfg.only_positive_rewards = True


def test_clip_to_positive_by_hand():
    # Weighted terms of 3 worlds (termination is term 1): rest +0.3 / -0.5 / -0.2, termination 0 / 0 / -10.
    weighted = np.array([[0.5, 0.0, -0.2], [-0.3, 0.0, -0.2], [0.1, -10.0, -0.3]], dtype=np.float32)
    reward = wp.array(weighted.sum(1), dtype=float, device="cpu")
    wp.launch(kw.clip_to_positive, dim=3, device="cpu",
              inputs=[wp.array(weighted, dtype=float, device="cpu"), 1, reward])
    np.testing.assert_allclose(reward.numpy(), [0.3, 0.0, -10.0], atol=1e-6)
    reward = wp.array(weighted.sum(1), dtype=float, device="cpu")  # no termination term: all of it clipped
    wp.launch(kw.clip_to_positive, dim=3, device="cpu",
              inputs=[wp.array(weighted, dtype=float, device="cpu"), -1, reward])
    np.testing.assert_allclose(reward.numpy(), [0.3, 0.0, 0.0], atol=1e-6)


def test_penalty_ramp_by_hand():
    # Weights: a positive term, two penalties, the termination (index 2) and another positive one.
    base = np.array([3.0, -1.0, -500.0, -10.0, 0.05], dtype=np.float32)
    start, ramp = 0.1, 100
    for step in (0, 50, 100, 400):
        out = wp.zeros(5, dtype=float, device="cpu")
        wp.launch(kw.ramp_penalties, dim=5, device="cpu", inputs=[
            wp.array(base, dtype=float, device="cpu"), 2, wp.array([step], dtype=int, device="cpu"), start, ramp,
            out])
        scale = start + (1.0 - start) * min(step / ramp, 1.0)
        np.testing.assert_allclose(out.numpy(), [3.0, -1.0 * scale, -500.0, -10.0 * scale, 0.05], rtol=1e-6)


def test_penalty_ramp_in_the_env(small_climb_terrain):
    cfg = climb_config(small_climb_terrain, penalty_ramp_steps=40, penalty_ramp_start=0.2)
    env = KleiynEnv(cfg, "cpu")
    env.buf.global_step.assign(np.array([10], dtype=np.int32))  # a quarter of the way: 0.2 + 0.8 / 4 = 0.4
    env.step(torch.zeros(N, env.num_actions))
    w = np.array([CLIMB_REWARDS[n] for n in env.terms])
    scaled = np.where((w < 0) & (np.array(env.terms) != "termination"), 0.4 * w, w)
    np.testing.assert_allclose(env.c_weights.numpy(), scaled, rtol=1e-6)
    raw = env.buf.raw.numpy()
    np.testing.assert_allclose(env.buf.weighted.numpy(), raw * scaled * env.step_dt, rtol=1e-5, atol=1e-7)
    assert float(env._log()["Curriculum/penalty_scale"]) == pytest.approx(0.4)  # the factor this step applied


def test_walk_reward_terms(walk_env):
    env = walk_env
    rng = np.random.default_rng(5)
    n = env.num_envs
    b = env.buf
    lin, ang, g = rng.normal(0, 0.7, (n, 3)), rng.normal(0, 0.7, (n, 3)), rng.normal(0, 0.5, (n, 3))
    cmd = rng.uniform(-1, 1, (n, 3))
    act, last = rng.normal(0, 1, (n, env.num_actions)), rng.normal(0, 1, (n, env.num_actions))
    air, first = rng.uniform(0, 1, (n, 4)), rng.integers(0, 2, (n, 4))
    for arr, val in ((b.lin_vel_b, lin), (b.ang_vel_b, ang), (b.gravity_b, g), (b.command, cmd), (b.clipped, act),
                     (b.last_actions, last), (b.landing_air_time, air)):
        arr.assign(val.astype(np.float32))
    b.first_contact.assign(first.astype(np.int32))
    b.fell.zero_()
    b.invalid.zero_()
    # Feet forces (rows PENALIZED..): none, on a tread (mostly vertical) or against a riser's face (mostly horizontal).
    kind = rng.integers(0, 3, (n, 4))
    heading = rng.normal(0, 1, (n, 4, 2))
    heading /= np.linalg.norm(heading, axis=-1, keepdims=True)
    feet = np.zeros((n, 4, 3))
    feet[kind == 1] = np.c_[0.5 * heading[kind == 1], np.ones((kind == 1).sum())]
    feet[kind == 2] = np.c_[heading[kind == 2], rng.uniform(-0.15, 0.15, (kind == 2).sum())]
    forces = np.zeros((n, CONTACT_BODIES, 3))
    forces[:, PENALIZED:] = feet * rng.uniform(5, 50, (n, 4, 1))
    contact = wp.array(forces.reshape(-1, 3).astype(np.float32), dtype=wp.vec3, device="cpu")
    env._rewards(contact)
    raw = b.raw.numpy()
    t = env.terms
    f = forces[:, PENALIZED:]
    riser = np.linalg.norm(f[..., :2], axis=-1) > 5.0 * np.abs(f[..., 2])  # legged_gym's stumble
    assert 0 < riser.any(1).sum() < n  # both outcomes drawn
    np.testing.assert_array_equal(raw[:, t.index("stumble")], riser.any(1).astype(np.float32))
    np.testing.assert_array_equal(raw[:, t.index("termination")], 0.0)
    # every term weighed by its own weight (indices follow WALK_TERMS), times the control period where it applies
    w = np.array([env.cfg.rewards.get(name, 0.0) for name in t])
    np.testing.assert_allclose(b.weighted.numpy(), raw * w * env._dt_scale, rtol=1e-5, atol=1e-7)
    sig = env.cfg.tracking_sigma
    moving = (cmd[:, :2] ** 2).sum(1) > 0.01
    np.testing.assert_allclose(raw[:, t.index("tracking_lin_vel")], np.exp(-((cmd[:, :2] - lin[:, :2]) ** 2).sum(1) / sig), rtol=1e-5)
    np.testing.assert_allclose(raw[:, t.index("tracking_ang_vel")], np.exp(-((cmd[:, 2] - ang[:, 2]) ** 2) / sig), rtol=1e-5)
    np.testing.assert_allclose(raw[:, t.index("lin_vel_z")], lin[:, 2] ** 2, rtol=1e-5)
    np.testing.assert_allclose(raw[:, t.index("ang_vel_xy")], (ang[:, :2] ** 2).sum(1), rtol=1e-5)
    np.testing.assert_allclose(raw[:, t.index("action_rate")], ((act - last) ** 2).sum(1), rtol=1e-5)
    np.testing.assert_allclose(raw[:, t.index("feet_air_time")], ((air - 0.5) * first).sum(1) * moving, rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------------------------------------------------------------
# Control
# ---------------------------------------------------------------------------------------------------------------------


def test_pd_torque_with_torque_speed_line():
    rng = np.random.default_rng(3)
    n, j = 64, 13
    cpw, dpw = 7 + j, 6 + j
    q, qd = rng.uniform(-2, 2, (n, cpw)), rng.uniform(-20, 20, (n, dpw))
    tgt = rng.uniform(-2, 2, (n, j))
    kp, kd = rng.uniform(20, 120, j), rng.uniform(0.5, 4, j)
    peak, speed = rng.uniform(10, 50, j), rng.uniform(10, 25, j)
    joint_f = wp.zeros(n * dpw, dtype=float, device="cpu")
    mean = wp.zeros((n, j), dtype=float, device="cpu")
    a = lambda x: wp.array(np.asarray(x, dtype=np.float32).ravel(), dtype=float, device="cpu")  # noqa: E731
    wp.launch(kc.pd_torques, dim=(n, j), device="cpu", inputs=[
        a(q), a(qd), wp.array(tgt.astype(np.float32), dtype=float, device="cpu"), a(kp), a(kd), a(peak), a(speed),
        1, cpw, dpw, 0.25, joint_f, mean])
    qj, qdj = q[:, 7:], qd[:, 6:]
    tau = kp * (tgt - qj) - kd * qdj
    limit = np.where(tau * qdj > 0, peak * np.clip(1 - np.abs(qdj) / speed, 0, 1), peak)
    ref = np.clip(tau, -limit, limit)
    got = joint_f.numpy().reshape(n, dpw)
    np.testing.assert_allclose(got[:, 6:], ref, rtol=1e-4, atol=1e-3)
    assert np.all(got[:, :6] == 0.0)  # the floating base is never driven
    np.testing.assert_allclose(mean.numpy(), 0.25 * ref, rtol=1e-4, atol=1e-3)
    # Faster than the no-load speed, a motor cannot drive the joint further at all.
    driving_fast = (tau * qdj > 0) & (np.abs(qdj) >= speed)
    assert driving_fast.any() and np.all(got[:, 6:][driving_fast] == 0.0)


# ---------------------------------------------------------------------------------------------------------------------
# Observations
# ---------------------------------------------------------------------------------------------------------------------


def test_observation_layout_is_the_papers():
    pol = policy_layout(1)
    assert [(k, s.start, s.stop) for k, s in pol.items()] == [
        ("ang_vel", 0, 3), ("gravity", 3, 6), ("joint_pos", 6, 19), ("joint_vel", 19, 32), ("commands", 32, 33)]
    assert [(k, s.stop - s.start) for k, s in CRITIC_LAYOUT.items()] == [
        ("wall_distance", 1), ("wall_normal", 3), ("joint_torque", 13), ("position", 3), ("orientation", 4),
        ("velocity", 3), ("ang_vel_world", 3), ("foot_friction", 4), ("link_mass", 18), ("external_force", 3),
        ("external_torque", 3)]  # fmt: skip
    assert CRITIC_LAYOUT["external_torque"].stop == 58


@pytest.fixture(scope="module")
def quiet_climb_env(small_climb_terrain):
    """No noise, for checking observation contents against Newton's state."""
    cfg = climb_config(small_climb_terrain)
    cfg.noise.enabled = False
    return KleiynEnv(cfg, "cpu")


def test_observations_match_newton_state(quiet_climb_env):
    env = quiet_climb_env
    for _ in range(5):
        obs, *_ = env.step(torch.zeros(N, env.num_actions))
    pol, cri = obs["policy"].numpy(), obs["critic"].numpy()
    lay = env.policy_layout
    w = env.world
    bq, bqd = w.body_q(), w.state_0.body_qd.numpy().reshape(N, -1, 6)
    q = w.joint_q()
    front = env.index.body("front_body")
    qf = bq[:, front, 3:]
    inv = lambda v: quat_rotate(qf * [-1, -1, -1, 1], v)  # noqa: E731
    np.testing.assert_allclose(pol[:, lay["gravity"]], inv(np.array([0, 0, -1.0])), atol=1e-5)
    np.testing.assert_allclose(pol[:, lay["ang_vel"]], inv(bqd[:, front, 3:]), atol=1e-4)
    np.testing.assert_allclose(pol[:, lay["joint_pos"]], q[:, 7:], atol=1e-6)
    np.testing.assert_allclose(pol[:, lay["joint_vel"]], w.joint_qd()[:, 6:], atol=1e-5)
    np.testing.assert_allclose(pol[:, lay["commands"]][:, 0], env.buf.command.numpy()[:, 0])
    assert np.all((pol[:, lay["commands"]] >= 0.0) & (pol[:, lay["commands"]] <= 0.6))
    origin = env.table.origins[env.buf.cell.numpy()]
    np.testing.assert_allclose(cri[:, CRITIC_LAYOUT["position"]], q[:, :3] - origin * [1, 1, 0], atol=1e-5)
    np.testing.assert_allclose(cri[:, CRITIC_LAYOUT["link_mass"]], w.model.body_mass.numpy().reshape(N, -1), rtol=1e-6)
    np.testing.assert_allclose(cri[:, CRITIC_LAYOUT["foot_friction"]], env.buf.foot_friction.numpy())
    mu = w.model.shape_material_mu.numpy()[env._foot_shape.numpy()]
    np.testing.assert_allclose(cri[:, CRITIC_LAYOUT["foot_friction"]], mu)
    wrench = env.buf.wrench.numpy()
    np.testing.assert_allclose(cri[:, CRITIC_LAYOUT["external_force"]], wrench[:, :3])
    np.testing.assert_allclose(cri[:, CRITIC_LAYOUT["external_torque"]], wrench[:, 3:])
    # Wall distance from the front body's centre of mass to the nearer wall plane, normal seen from the front body.
    width = env.table.params["width"][env.buf.cell.numpy()]
    com = bq[:, front, :3] + quat_rotate(qf, w.model.body_com.numpy()[front])
    x = com[:, 0] - origin[:, 0]
    np.testing.assert_allclose(cri[:, CRITIC_LAYOUT["wall_distance"]][:, 0], width / 2 - np.abs(x), atol=1e-5)
    normal = np.where((x > 0)[:, None], [-1.0, 0, 0], [1.0, 0, 0])
    np.testing.assert_allclose(cri[:, CRITIC_LAYOUT["wall_normal"]], inv(normal), atol=1e-5)


# ---------------------------------------------------------------------------------------------------------------------
# Resets, NaN, curriculum, randomisation
# ---------------------------------------------------------------------------------------------------------------------


def test_masked_reset_changes_exactly_those_worlds(climb_env):
    env = climb_env
    for _ in range(10):
        env.step(torch.randn(N, env.num_actions))
    w, b = env.world, env.buf
    before_q, before_qd, before_bq = w.joint_q(), w.joint_qd(), w.body_q()
    before_len = b.episode_length.numpy().copy()
    mask = np.array([True, False, True, False])
    b.reset.assign(mask)
    b.reset_world_mask.assign(np.append(mask, False))
    env._reset_masked()
    q, qd, bq = w.joint_q(), w.joint_qd(), w.body_q()
    spawn = env.c_cell_spawn_q.numpy()[b.cell.numpy()]
    for i in range(N):
        if mask[i]:
            np.testing.assert_allclose(q[i], spawn[i], atol=1e-6)
            assert np.all(qd[i] == 0.0) and b.episode_length.numpy()[i] == 0
            np.testing.assert_allclose(bq[i, 0, :3], spawn[i, :3], atol=1e-6)  # forward kinematics followed
        else:
            np.testing.assert_array_equal(q[i], before_q[i])
            np.testing.assert_array_equal(qd[i], before_qd[i])
            np.testing.assert_array_equal(bq[i], before_bq[i])
            assert b.episode_length.numpy()[i] == before_len[i]
    b.reset.zero_()
    b.reset_world_mask.zero_()


def test_worlds_start_spread_alike_over_the_columns(small_climb_terrain):
    """World i starts in column i % columns of the start level: every block of as many worlds as columns meets each
    column once (an evaluation's conditions and wall seeds stay balanced)."""
    curriculum = dataclasses.replace(make_config("climb").curriculum, start_level=1)
    env = KleiynEnv(climb_config(small_climb_terrain, curriculum=curriculum, braced_start_share=0.0), "cpu")
    t = env.table
    assert np.array_equal(env.buf.cell.numpy(), 1 * t.num_columns + np.arange(N) % t.num_columns)
    origin = t.origins[1 * t.num_columns + np.arange(N) % t.num_columns]
    np.testing.assert_allclose(env.world.joint_q()[:, :2], origin[:, :2], atol=0.05)  # and the robots stand there


def test_nan_in_one_world_resets_only_that_world(small_climb_terrain):
    env = KleiynEnv(climb_config(small_climb_terrain), "cpu")
    for _ in range(3):
        env.step(torch.zeros(N, env.num_actions))
    qd = env.world.state_0.joint_qd.numpy().reshape(N, -1).copy()
    qd[2, 8] = np.nan
    env.world.state_0.joint_qd.assign(qd.ravel())
    lengths = env.buf.episode_length.numpy().copy()
    obs, rew, done, extras = env.step(torch.zeros(N, env.num_actions))
    assert done.tolist() == [0.0, 0.0, 1.0, 0.0]
    assert env.buf.invalid.numpy().tolist() == [0, 0, 1, 0]
    assert np.isfinite(env.world.joint_q()).all() and np.isfinite(env.world.joint_qd()).all()
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all() and torch.isfinite(rew).all()
    assert rew[2] == 0.0 and not extras["time_outs"][2]
    new = env.buf.episode_length.numpy()
    assert new[2] == 0 and all(new[i] == lengths[i] + 1 for i in (0, 1, 3))
    assert extras["log"]["Metrics/invalid_resets_total"].item() == 1.0
    assert extras["log"]["Episode/invalid"].item() > 0.0


def _curriculum_case(env, success, max_height, levels):
    b = env.buf
    n = env.num_envs
    b.reset.assign(np.ones(n, dtype=bool))
    b.success.assign(np.asarray(success, dtype=np.int32))
    b.invalid.zero_()
    b.max_height.assign(np.asarray(max_height, dtype=np.float32))
    b.level.assign(np.asarray(levels, dtype=np.int32))
    env._curriculum()
    return b.level.numpy().copy(), b.cell.numpy().copy()


def test_curriculum_promotes_and_demotes(climb_env):
    env = climb_env
    cur, t = env.cfg.curriculum, env.table
    # success -> up; reached promote_height -> up; stuck below demote_height -> down; in between -> stays.
    levels, cells = _curriculum_case(
        env, [1, 0, 0, 0], [3.0, cur.promote_height + 0.01, cur.demote_height - 0.1, 1.2], [0, 1, 1, 1])
    assert levels.tolist() == [1, 2, 0, 1]
    assert np.all(cells // t.num_columns == levels) and np.all(t.level[cells] == levels)
    # Clamped at both ends of the grid.
    levels, _ = _curriculum_case(env, [1, 1, 0, 0], [3.0, 3.0, 0.0, 0.0], [2, 2, 0, 0])
    assert levels.tolist() == [2, 2, 0, 0]
    # Columns are drawn at random: over many resets, both widths appear.
    seen = set()
    for step in range(8):
        env.buf.global_step.assign(np.array([step], dtype=np.int32))  # the draw is seeded by world and step
        seen |= set(_curriculum_case(env, [0] * N, [1.2] * N, [1] * N)[1] % t.num_columns)
    assert seen == {0, 1}
    env.buf.reset.zero_()


def test_env_state_round_trip(climb_env):
    """What a resumed chunk restores: the step counter and each world's level, with the world moved to a cell of
    that level (same column) and a fresh episode there."""
    env, t, b = climb_env, climb_env.table, climb_env.buf
    saved = {"global_step": 123, "level": torch.tensor([2, 1, 0, 2])}
    columns = b.cell.numpy() % t.num_columns
    b.episode_length.assign(np.full(N, 7, dtype=np.int32))
    assert env.load_state_dict(saved)
    assert int(b.global_step.numpy()[0]) == 123
    assert b.level.numpy().tolist() == [2, 1, 0, 2]
    cells = b.cell.numpy()
    assert np.all(t.level[cells] == [2, 1, 0, 2]) and np.all(cells % t.num_columns == columns)
    assert np.all(b.episode_length.numpy() == 0)
    root = env.world.joint_q()[:, :3]
    # Standing in its new cell: within the cell's walls (x) and near its origin along the walls (y).
    assert np.all(np.abs(root[:, 0] - t.origins[cells, 0]) < t.params["width"][cells] / 2)
    assert np.all(np.abs(root[:, 1] - t.origins[cells, 1]) < 0.2)
    state = env.state_dict()
    assert state["global_step"] == 123 and state["level"].tolist() == [2, 1, 0, 2]
    # Another world count: only the counter is taken.
    assert not env.load_state_dict({"global_step": 5, "level": torch.zeros(N + 1, dtype=torch.int32)})
    assert int(b.global_step.numpy()[0]) == 5 and b.level.numpy().tolist() == [2, 1, 0, 2]
    env.load_state_dict({"global_step": 0, "level": torch.zeros(N, dtype=torch.int32)})  # as the other tests expect


def test_box_terrain_follows_each_world_to_its_new_cell(small_climb_terrain):
    """terrain_boxes: each world holds its own cell as boxes (MuJoCo's collision); moved to another cell, the
    world's walls move with it in Newton's model and in MuJoCo's geoms, and the robot stands there. (Whole wall
    faces here, one box each; the tiled ones: test_box_terrain_tiles_carry_each_cells_roughness.)"""
    env = KleiynEnv(climb_config(small_climb_terrain, terrain_boxes=True, terrain_box_tile=0.0), "cpu")
    t, b, w = env.table, env.buf, env.world
    assert w.sim.use_mujoco_contacts and w.collision_pipeline is None and w.graph is not None
    assert env.load_state_dict({"global_step": 0, "level": torch.tensor([2, 1, 0, 2])})
    columns = np.array([1, 0, 1, 0])  # and another width each: move every world by hand to (level, column)
    b.cell.assign((b.level.numpy() * t.num_columns + columns).astype(np.int32))
    env._restart_all()
    zero = torch.zeros(N, env.num_actions)
    for _ in range(25):
        env.step(zero)
    cells = b.cell.numpy()
    k = T.BOX_ARC_SEGMENTS
    first = np.unique(w.model.shape_world.numpy(), return_index=True)[1][1:]
    xform, scale = w.model.shape_transform.numpy(), w.model.shape_scale.numpy()
    geom_shape = w.solver.mjc_geom_to_newton_shape.numpy()  # (worlds, geoms): the Newton shape of each MuJoCo geom
    geom_xpos = w.solver.mjw_data.geom_xpos.numpy()
    for i, c in enumerate(cells):
        ox, oy, _ = t.origins[c]
        half = t.params["width"][c] / 2
        cell = T.ChimneyCell(width=2 * half, radius=t.params["radius"][c])
        z0 = T.arc_slab_faces(cell)[-1, 1]  # the face boxes: from where the arc's slabs end to the wall top
        for side, row in ((-1, 0), (1, 1 + k)):  # inner face on the wall plane x = +-w/2
            shape = first[i] + w.cell_box_shapes[row]
            centre = np.array([ox + side * (half + T.WALL_THICKNESS / 2), oy, (z0 + 4.0) / 2])
            assert xform[shape, :3] == pytest.approx(centre, abs=1e-5)
            assert scale[shape] == pytest.approx([T.WALL_THICKNESS / 2, t.params["length"][c] / 2, (4.0 - z0) / 2],
                                                 abs=1e-6)
            (geom,) = np.flatnonzero(geom_shape[i] == shape)
            assert geom_xpos[i, geom] == pytest.approx(centre, abs=1e-5)  # MuJoCo's geom followed
    root = w.joint_q()[:, :3]
    assert np.all(np.abs(root[:, 0] - t.origins[cells, 0]) < 0.05)  # centred between its new walls
    assert np.all(root[:, 2] > 0.3)  # standing, not fallen
    assert np.all(b.episode_length.numpy() == 25)  # no world ended its episode


def test_box_terrain_tiles_carry_each_cells_roughness(small_climb_terrain):
    """terrain_box_tile: the same tile grid in every cell, flat walls at level 0, bumps within each cell's roughness
    above it; robots stand on the tiled walls (here with 12 slabs per arc, terrain_box_arc_segments, not the
    default)."""
    t = read_cell_table(small_climb_terrain)
    rows = cell_box_table(t, tile=0.5, arc_segments=12)
    ny, nz = int(np.ceil(t.params["length"].max() / 0.5)), int(np.ceil(3.0 / 0.5))
    assert rows.shape == (t.num_cells, 2 * (ny * nz + 12), 7)
    for c in range(t.num_cells):
        left = rows[c, : ny * nz]  # the left wall's tiles: inner face at x = origin - w/2 + bump
        bump = left[:, 0] + left[:, 4] - (t.origins[c, 0] - t.params["width"][c] / 2)
        assert np.abs(bump).max() <= t.params["roughness"][c] + 1e-9
        assert (np.ptp(bump) > 0) == (t.params["roughness"][c] > 0)
    env = KleiynEnv(climb_config(small_climb_terrain, terrain_boxes=True, terrain_box_tile=0.5,
                                 terrain_box_arc_segments=12), "cpu")
    assert len(env.world.cell_box_shapes) == rows.shape[1]
    assert env.load_state_dict({"global_step": 0, "level": torch.tensor([2, 2, 1, 0])})  # rough levels too
    for _ in range(25):
        env.step(torch.zeros(N, env.num_actions))
    root = env.world.joint_q()[:, :3]
    cells = env.buf.cell.numpy()
    assert np.all(np.abs(root[:, 0] - t.origins[cells, 0]) < 0.05) and np.all(root[:, 2] > 0.3)
    with pytest.raises(ValueError, match="terrain_box_tile"):
        cell_box_table(t, tile=-1.0)
    with pytest.raises(ValueError, match="terrain_box_arc_segments"):
        cell_box_table(t, arc_segments=0)


def test_schedule_and_fixed_curriculum(small_climb_terrain):
    cfg = climb_config(small_climb_terrain)
    cfg.curriculum = dataclasses.replace(cfg.curriculum, mode="schedule", schedule_steps=30)
    env = KleiynEnv(cfg, "cpu")
    env.buf.global_step.assign(np.array([20], dtype=np.int32))  # 2/3 of the way: level 2 of 3
    levels, _ = _curriculum_case(env, [0] * N, [0.0] * N, [0] * N)
    assert levels.tolist() == [2] * N
    env.cfg.curriculum.mode = "fixed"  # the kernel reads the mode at launch
    levels, _ = _curriculum_case(env, [1] * N, [3.0] * N, [1] * N)
    assert levels.tolist() == [1] * N


def test_fixed_radius_terrain(tmp_path, monkeypatch):
    import kleiyn_newton.env as env_mod

    monkeypatch.setattr(env_mod, "CACHE_DIR", tmp_path)
    cfg = make_config("climb", num_envs=2, fixed_radius=0.26)
    path = env_mod.resolve_terrain(cfg)
    from kleiyn_newton.assets.terrain import read_cell_table

    params = read_cell_table(path).params
    assert np.allclose(params["radius"], 0.26)
    # r frozen, the roughness still rising over the levels, from none to the grid's largest
    from kleiyn_newton.terrain import ClimbGridConfig

    grid = ClimbGridConfig()
    assert np.allclose(np.unique(params["roughness"]), np.linspace(0.0, grid.roughness_max, grid.levels))
    with pytest.raises(ValueError, match="fixed_radius"):
        env_mod.resolve_terrain(make_config("climb", fixed_radius=0.6))


def test_randomised_values_in_range_and_different(climb_env):
    env = climb_env
    rz = env.cfg.randomization
    mu = env.buf.foot_friction.numpy()
    assert np.all((mu >= rz.foot_friction[0]) & (mu <= rz.foot_friction[1]))
    assert len(np.unique(mu)) == mu.size  # every foot of every world its own draw
    mass = env.world.model.body_mass.numpy().reshape(N, -1)
    nominal = np.array([link.mass for link in robot.SPEC.links])
    scale = mass / nominal
    assert np.all((scale >= rz.mass_scale[0] - 1e-6) & (scale <= rz.mass_scale[1] + 1e-6))
    assert np.all(np.std(scale, axis=0) > 0)
    inertia = env.world.model.body_inertia.numpy().reshape(N, -1, 3, 3)
    nominal_i = np.array([np.diag(link.inertia) for link in robot.SPEC.links])
    ratio = inertia[:, :, 0, 0] / nominal_i[None, :, 0, 0] / scale
    assert np.all((ratio >= rz.inertia_scale[0] - 1e-5) & (ratio <= rz.inertia_scale[1] + 1e-5))
    # In-episode draws: wrench bounds, commands in their range.
    wrench = env.buf.wrench.numpy()
    assert np.all(np.abs(wrench[:, :3]) <= rz.external_force) and np.all(np.abs(wrench[:, 3:]) <= rz.external_torque)
    assert len(np.unique(wrench[:, 0])) == N
    cmd = env.buf.command.numpy()[:, 0]
    assert np.all((cmd >= 0.0) & (cmd <= 0.6)) and len(np.unique(cmd)) == N


def test_pushes_change_base_velocity_within_range(small_climb_terrain):
    cfg = climb_config(small_climb_terrain)
    cfg.randomization = dataclasses.replace(cfg.randomization, push_interval_s=0.02)  # every step
    env = KleiynEnv(cfg, "cpu")
    b = env.buf
    qd = env.world.state_0.joint_qd
    before = qd.numpy().reshape(N, -1)[:, :3].copy()
    from kleiyn_newton.kernels import randomization as kr

    b.episode_length.assign(np.ones(N, dtype=np.int32))
    wp.launch(kr.push_robots, dim=N, device="cpu", inputs=[
        cfg.seed, b.global_step, b.episode_length, 1, wp.vec2(*cfg.randomization.push_velocity),
        env.index.dofs_per_world, qd])
    dv = np.linalg.norm(qd.numpy().reshape(N, -1)[:, :3] - before, axis=1)
    assert np.all(dv <= 1.0 + 1e-6) and np.all(dv > 0) and len(np.unique(dv.round(6))) == N


def _steer_numpy(heading, yaw, gain, low, high):
    """legged_gym's heading command: gain * wrap_to_pi(heading - yaw), clipped to the yaw-rate range."""
    error = np.arctan2(np.sin(heading - yaw), np.cos(heading - yaw))
    return np.clip(gain * error, low, high)


def test_steer_to_heading_matches_wrapped_heading_error():
    from kleiyn_newton.kernels import randomization as kr

    rng = np.random.default_rng(5)
    # around the wrap (heading and yaw on either side of +-pi), small errors inside the clip, large ones at it
    heading = np.r_[3.1, -3.1, 0.3, -2.0, rng.uniform(-np.pi, np.pi, 60)].astype(np.float32)
    yaw = np.r_[-3.1, 3.1, 0.1, 2.5, rng.uniform(-np.pi, np.pi, 60)].astype(np.float32)
    n = len(heading)
    command = wp.array(rng.uniform(-1, 1, (n, 3)).astype(np.float32), dtype=float, device="cpu")
    before = command.numpy().copy()
    lo = wp.array(np.array([-1.0, -0.5, -1.0], np.float32), dtype=float, device="cpu")
    hi = wp.array(np.array([1.0, 0.5, 1.0], np.float32), dtype=float, device="cpu")
    wp.launch(kr.steer_to_heading, dim=n, device="cpu", inputs=[
        wp.array(heading, dtype=float, device="cpu"), wp.array(yaw, dtype=float, device="cpu"), 0.5, lo, hi,
        command])
    out = command.numpy()
    np.testing.assert_allclose(out[:, 2], _steer_numpy(heading, yaw, 0.5, -1.0, 1.0), atol=1e-5)
    np.testing.assert_array_equal(out[:, :2], before[:, :2])  # the planar command is left alone
    assert out[0, 2] == pytest.approx(0.5 * (6.2 - 2 * np.pi), abs=1e-5)  # 3.1 - (-3.1) wraps to -0.083 rad


def test_walk_env_steers_its_yaw_rate_command_to_a_drawn_heading(walk_env):
    env = walk_env
    assert env.cfg.heading_gain == 0.5
    env.step(torch.zeros(N, env.num_actions))
    b = env.buf
    heading, yaw, cmd = b.heading.numpy(), b.yaw.numpy(), b.command.numpy()
    assert np.all(np.abs(heading) <= np.pi) and len(np.unique(heading)) == N
    np.testing.assert_allclose(cmd[:, 2], _steer_numpy(heading, yaw, 0.5, -1.0, 1.0), atol=1e-5)
    lay = env.policy_layout["commands"]
    np.testing.assert_allclose(env.get_observations()["policy"][:, lay].numpy(), cmd, atol=1e-6)


# ---------------------------------------------------------------------------------------------------------------------
# Rollouts, zero-copy, graph vs eager
# ---------------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("task", ["climb", "walk"])
def test_rollout_random_actions(task, climb_env, walk_env):
    env = climb_env if task == "climb" else walk_env
    obs = env.get_observations()
    assert obs["policy"].shape == (N, 33 if task == "climb" else 35) and obs["critic"].shape == (N, 58)
    # Half the worlds 50 steps before their time limit: episodes end within the rollout whether or not any falls.
    env.episode_length_buf = torch.tensor([env.max_episode_length - 50, 0] * (N // 2))
    finished = 0
    for _ in range(100):
        obs, rew, done, extras = env.step(torch.randn(N, env.num_actions))
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all()
        assert torch.isfinite(rew).all() and rew.shape == (N,) and done.shape == (N,)
        finished += int(done.sum())
    log = extras["log"]
    assert finished >= N // 2
    assert int(log[EPISODES_LOGGED]) >= N // 2  # the worlds behind the episode means: those that finished one
    assert all(f"Episode_Reward/{t}" in log for t in env.terms)
    assert {"Episode/success", "Episode/length_s", "Curriculum/level"} <= set(log)
    assert all(torch.isfinite(v) for v in log.values())
    assert extras["time_outs"].dtype == torch.bool
    if env.world.collision_pipeline is not None:  # meshes: robots touch the terrain, and no contact was dropped
        capacity = env.world.contacts.rigid_contact_max
        assert capacity == N * env.cfg.sim.rigid_contact_max_per_world
        assert 0.0 < log["Metrics/contact_buffer_use"] <= 1.0


def test_zero_copy_and_no_host_reads_in_step(climb_env, monkeypatch):
    env = climb_env
    assert env._t_policy.data_ptr() == env.buf.policy.ptr
    assert env._t_critic.data_ptr() == env.buf.critic.ptr
    assert env._t_actions.data_ptr() == env.buf.actions.ptr
    obs1 = env.get_observations()
    assert obs1["policy"].data_ptr() != env._t_policy.data_ptr()  # rsl-rl keeps what it acted on: a copy

    def forbidden(*_a, **_k):
        raise AssertionError("host read inside step()")

    monkeypatch.setattr(wp.array, "numpy", forbidden)
    monkeypatch.setattr(torch.Tensor, "item", forbidden)
    monkeypatch.setattr(torch.Tensor, "cpu", forbidden)
    monkeypatch.setattr(torch.Tensor, "tolist", forbidden)
    for _ in range(3):
        env.step(torch.zeros(N, env.num_actions))
    monkeypatch.undo()
    assert env.world.graph is not None  # the step is one replayed graph


def test_graph_replay_equals_eager_launches(small_climb_terrain):
    envs = []
    for graph in (True, False):
        cfg = climb_config(small_climb_terrain, sim=SimConfig(use_graph=graph))
        envs.append(KleiynEnv(cfg, "cpu"))
    assert envs[0].world.graph is not None and envs[1].world.graph is None
    gen = torch.Generator().manual_seed(0)
    for _ in range(15):
        a = torch.randn(N, envs[0].num_actions, generator=gen)
        outs = [e.step(a) for e in envs]
    for k in ("policy", "critic"):
        torch.testing.assert_close(outs[0][0][k], outs[1][0][k], rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(outs[0][1], outs[1][1], rtol=1e-4, atol=1e-5)


def test_episode_length_buf_assignment_reaches_the_kernels(walk_env):
    env = walk_env
    env.episode_length_buf = torch.randint_like(env.episode_length_buf, high=int(env.max_episode_length))
    target = env.episode_length_buf.clone()
    np.testing.assert_array_equal(env.buf.episode_length.numpy(), target.numpy())


def test_walk_log_has_each_terrain_types_mean_level(walk_env):
    env, t = walk_env, walk_env.table
    saved = env.buf.level.numpy().copy(), env.buf.cell.numpy().copy()
    rng = np.random.default_rng(3)
    level = rng.integers(0, t.num_levels, N).astype(np.int32)
    column = np.arange(N) % t.num_columns
    try:
        env.buf.level.assign(level)
        env.buf.cell.assign((level * t.num_columns + column).astype(np.int32))
        log = env._log()
        for c, name in enumerate(t.column_names):
            assert float(log[f"Curriculum/level_{name}"]) == pytest.approx(level[column == c].mean())
    finally:
        env.buf.level.assign(saved[0])
        env.buf.cell.assign(saved[1])


def test_no_waist_env_keeps_the_layout(small_climb_terrain):
    env = KleiynEnv(climb_config(small_climb_terrain, waist=False), "cpu")
    assert env.num_actions == 12
    obs, *_ = env.step(torch.zeros(N, 12))
    w = robot.JOINT_NAMES.index("waist")
    assert obs["policy"].shape == (N, 33)
    assert np.all(env.buf.joint_pos.numpy()[:, w] == 0) and np.all(env.buf.torque.numpy()[:, w] == 0)
    assert torch.all(obs["policy"][:, env.policy_layout["joint_pos"]][:, w].abs() <= env.cfg.noise.joint_pos)
    with pytest.raises(ValueError, match="no-waist"):
        KleiynEnv(make_config("climb", num_envs=1, terrain="climb_eval", waist=False), "cpu")


def test_bad_configs():
    with pytest.raises(ValueError, match="unknown task"):
        make_config("swim")
    with pytest.raises(ValueError, match="num_envs"):
        KleiynEnv(make_config("walk", num_envs=0), "cpu")
    with pytest.raises(ValueError, match="unknown reward"):
        KleiynEnv(make_config("walk", num_envs=1, rewards={"flying": 1.0}), "cpu")
    with pytest.raises(FileNotFoundError, match="terrain"):
        KleiynEnv(make_config("walk", num_envs=1, terrain="/nope.usdc"), "cpu")


def test_braced_starts_put_the_robot_on_the_walls_of_its_cell(small_climb_terrain):
    """braced_start_share = 1: every reset world starts level with its waist at a height drawn from the range above
    its cell's floor, every foot centre one foot radius inside its wall (walls from the cell table), above the arcs.
    (That such a stance holds under pressing PD targets: test_world's bracing test.)"""
    env = KleiynEnv(climb_config(small_climb_terrain, braced_start_share=1.0, braced_start_height=(1.4, 1.6)), "cpu")
    t, b, w = env.table, env.buf, env.world
    # the first episodes too (the only ones an evaluation counts), not only those after a reset
    assert np.all(b.braced.numpy() == 1) and np.all(w.joint_q()[:, 2] > 1.3)
    env._restart_all()
    cells = b.cell.numpy()
    assert np.all(b.braced.numpy() == 1)
    floor = np.zeros(len(cells))  # the chimney cells' floors lie at z = 0 (their origins: the spawn height above)
    q, bq = w.joint_q(), w.body_q()
    height = q[:, 2] - floor
    assert np.all((height >= 1.4) & (height <= 1.6)) and np.ptp(height) > 0  # drawn per world
    assert np.allclose(q[:, 3:7], [0.0, 0.0, 0.0, 1.0])  # level
    np.testing.assert_allclose(b.spawn_height.numpy(), q[:, 2], atol=1e-6)  # climbing is counted from there
    for i, c in enumerate(cells):
        half = t.params["width"][c] / 2
        for leg, body in zip(robot.LEGS, env.index.foot_bodies):
            x, _, z = bq[i, body, :3]
            wall = t.origins[c, 0] + robot.LEG_SIGNS[leg][0] * half  # the front feet on the +x wall
            assert abs(abs(x - wall) - robot.FOOT_RADIUS) < 0.01, (leg, x, wall)
            assert z - floor[i] > T.ChimneyCell().arc_height  # on the vertical wall, above the arc
    for _ in range(10):  # the policy's first steps from there: a valid simulation (zero actions let it drop)
        obs, *_ = env.step(torch.zeros(N, env.num_actions))
    assert torch.isfinite(obs["policy"]).all() and int(env._invalid_total) == 0
    with pytest.raises(ValueError, match="braced_start_height"):
        KleiynEnv(climb_config(small_climb_terrain, braced_start_share=0.5, braced_start_height=(0.6, 1.0)), "cpu")
    with pytest.raises(ValueError, match="braced_start_share"):
        KleiynEnv(climb_config(small_climb_terrain, braced_start_share=1.5), "cpu")


def test_a_braced_default_pose_holds_the_robot_on_the_walls_at_zero_action(small_climb_terrain):
    """default_brace_gap: zero actions target the braced stance of a chimney that wide. Its hip and knee targets put
    each foot, by planar forward kinematics in numpy, BRACE_DROP below its hip and at that chimney's wall (front
    feet forward, hind feet back); collars and waist keep the standing pose. On the walls (0.9 and 1.1 m, braced
    starts) the feet then press 5-15 cm past them and hold the robot, where the standing pose lets it drop."""
    gap = 1.2

    def hold(default_brace_gap):
        """Falls and the waist's drop over 1 s of zero actions from braced starts."""
        env = KleiynEnv(climb_config(small_climb_terrain, braced_start_share=1.0, braced_start_height=(1.4, 1.6),
                                     default_brace_gap=default_brace_gap), "cpu")
        start, falls = env.world.joint_q()[:, 2].copy(), 0
        for _ in range(50):
            env.step(torch.zeros(N, env.num_actions))
            falls += int(env.buf.fell.numpy().sum())
        return env, falls, start - env.world.joint_q()[:, 2]

    env, falls, drop = hold(gap)
    assert falls == 0 and np.all(drop < 0.15), drop
    standing_falls, standing_drop = hold(0.0)[1:]
    assert standing_falls > 0 or np.max(standing_drop) > 0.5, standing_drop  # the standing pose does not hold
    default = dict(zip(env.index.joint_names, env.c_default.numpy()))
    l1, l2 = robot.THIGH_LENGTH, robot.CALF_LENGTH
    for leg in robot.LEGS:
        sx = robot.LEG_SIGNS[leg][0]
        hip, knee = sx * default[f"{leg}_hip"], sx * default[f"{leg}_knee"]  # hind legs: the mirror image
        foot_x = -l1 * np.sin(hip) - l2 * np.sin(hip + knee)  # forward of the hip, for a front leg
        foot_z = -l1 * np.cos(hip) - l2 * np.cos(hip + knee)
        assert abs(foot_x - (gap / 2 - robot.FOOT_RADIUS - robot.HIP_X)) < 1e-6 and abs(foot_z + robot.BRACE_DROP) < 1e-6
        assert default[f"{leg}_collar"] == 0.0
    assert default[robot.WAIST_JOINT] == robot.SPEC.joint(robot.WAIST_JOINT).default
    with pytest.raises(ValueError, match="default_brace_gap 3.0 m"):  # beyond the legs' reach
        KleiynEnv(climb_config(small_climb_terrain, default_brace_gap=3.0), "cpu")


def test_episodes_from_braced_starts_leave_the_curriculum_and_the_logs_alone():
    """The two kernels at a reset, by hand: two worlds end a successful episode (a success promotes), one of them
    from a braced start. That one keeps its level and its last logged episode; both clear their reward sums."""
    from kleiyn_newton.kernels import episodes as ke

    n, terms = 2, 3
    a = lambda v, dtype=float: wp.array(np.asarray(v), dtype=dtype, device="cpu")  # noqa: E731
    reset, braced = a([True, True], wp.bool), a([1, 0], int)
    sums = a(np.ones((n, terms)))
    last = a(np.full((n, terms + len(ke.EPISODE_STATS)), -7.0))
    has = a([0.0, 0.0])
    ones, zeros = a([1, 1], int), a([0, 0], int)
    wp.launch(ke.finish_episodes, dim=n, device="cpu", inputs=[
        reset, sums, terms, a([50, 50], int), 0.02, ones, zeros, zeros, zeros, a([2.5, 2.5]), a([0.4, 0.4]),
        a(np.zeros((n, 3)), wp.vec3), a([1, 1], int), braced, last, has])
    np.testing.assert_array_equal(sums.numpy(), 0.0)
    np.testing.assert_array_equal(has.numpy(), [0.0, 1.0])
    np.testing.assert_array_equal(last.numpy()[0], -7.0)  # the braced world's last floor episode stays
    np.testing.assert_allclose(last.numpy()[1, :terms], 1.0 / (50 * 0.02))  # per second
    level, cell = a([1, 1], int), a([4, 4], int)
    wp.launch(ke.update_curriculum, dim=n, device="cpu", inputs=[
        reset, 0, 0, ones, zeros, a([2.5, 2.5]), a(np.zeros((n, 3)), wp.vec3), a(np.zeros((n, 3))), a([50, 50], int),
        0.02, 2.0, 0.8, a([0], int), 1000, 3, 2, 0, braced, level, cell])
    np.testing.assert_array_equal(level.numpy(), [1, 2])
    assert cell.numpy()[0] // 2 == 1 and cell.numpy()[1] // 2 == 2  # level-major cells, 2 columns


# ---------------------------------------------------------------------------------------------------------------------
# Weight assist
# ---------------------------------------------------------------------------------------------------------------------


def weight_rule(scale, success, fell, invalid, gain, a, braced=False):
    """numpy reference of the weight-assist rule (tasks/climb.py WeightAssistConfig)."""
    if invalid or (braced and not a.count_braced):
        return scale
    if success or gain >= a.climb_gain:
        scale += a.step
    elif fell or gain < a.stall_gain:
        scale -= a.step
    return min(max(scale, a.lightest), 1.0)


def test_weight_assist_rule_by_hand():
    from kleiyn_newton.kernels import assist as ka
    from kleiyn_newton.tasks.climb import WeightAssistConfig

    a = WeightAssistConfig(enabled=True, start=0.5, lightest=0.3, step=0.1, climb_gain=1.0, stall_gain=0.3)
    # climbed, succeeded, fell, stalled, in between, exploded, at the ceiling, at the floor, not reset
    scale = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.95, 0.35, 0.5]
    success = [0, 1, 0, 0, 0, 0, 1, 0, 0]
    fell = [0, 0, 1, 0, 0, 0, 0, 1, 1]
    invalid = [0, 0, 0, 0, 0, 1, 0, 0, 0]
    spawn = np.full(9, 0.4)
    peak = spawn + [1.2, 0.1, 1.5, 0.1, 0.6, 2.0, 3.0, 0.0, 0.0]
    reset = [True] * 8 + [False]
    c = lambda v, dtype=float: wp.array(np.asarray(v), dtype=dtype, device="cpu")  # noqa: E731
    braced = [0, 1, 0, 1, 0, 0, 0, 0, 0]  # a success and a stall that started braced

    def update(a):
        """The kernel's next scales and gravities, and the reference's scales."""
        s, g = c(scale), c(np.zeros((9, 3)), wp.vec3)
        wp.launch(ka.update_weight, dim=9, device="cpu", inputs=[
            c(reset, wp.bool), c(invalid, int), c(success, int), c(fell, int), c(peak), c(spawn), c(braced, int),
            int(a.count_braced), a.climb_gain, a.stall_gain, a.step, a.lightest, 9.81, s, g])
        want = [weight_rule(scale[w], success[w], fell[w], invalid[w], peak[w] - spawn[w], a, braced[w]) if reset[w]
                else scale[w] for w in range(9)]
        return s.numpy(), g.numpy(), want

    s, g, want = update(a)  # braced episodes counted (the default)
    np.testing.assert_allclose(s, want, rtol=1e-6)
    np.testing.assert_allclose(want[:5], [0.6, 0.6, 0.6, 0.4, 0.5])  # the rule as the config's comment states it
    moved = [w for w in range(9) if reset[w] and not invalid[w]]
    np.testing.assert_allclose(g[moved], [[0.0, 0.0, -9.81 * want[w]] for w in moved], rtol=1e-6)
    np.testing.assert_array_equal(g[[5, 8]], 0.0)  # untouched

    # count_braced=False: the braced episodes leave their worlds' weight alone
    a.count_braced = False
    s, g, want = update(a)
    np.testing.assert_allclose(s, want, rtol=1e-6)
    np.testing.assert_allclose(s[:5], [0.6, 0.5, 0.6, 0.5, 0.5], rtol=1e-6)
    np.testing.assert_array_equal(g[[1, 3]], 0.0)  # not written either


def test_weight_assist_lightens_the_robot_in_the_physics(small_climb_terrain):
    """Standing still on the floor, the ground carries each world's weight times its gravity scale (the contact
    forces on the sensed links, feet included, against m g s); the critic sees the carried masses; a resumed run
    gets its scales back."""
    from kleiyn_newton.tasks.climb import WeightAssistConfig

    cfg = climb_config(small_climb_terrain, weight_assist=WeightAssistConfig(enabled=True, start=0.5, step=0.2))
    cfg.randomization = dataclasses.replace(cfg.randomization, push_velocity=(0.0, 0.0), external_force=0.0,
                                            external_torque=0.0)
    env = KleiynEnv(cfg, "cpu")
    scales = np.array([0.3, 0.5, 0.8, 1.0])
    env.load_state_dict({"global_step": 0, "level": torch.zeros(N, dtype=torch.int32),
                         "weight_scale": torch.tensor(scales)})
    for _ in range(60):  # 1.2 s: settled
        obs, *_ = env.step(torch.zeros(N, env.num_actions))
    mass = env.world.model.body_mass.numpy().reshape(N, -1)
    force = env.sensor.total_force.numpy().reshape(N, -1, 3)  # rows w * 10 + k: every link that can touch
    np.testing.assert_allclose(np.abs(force[:, :, 2].sum(1)), mass.sum(1) * 9.81 * scales, rtol=0.02)
    np.testing.assert_allclose(obs["critic"][:, CRITIC_LAYOUT["link_mass"]].numpy(), mass * scales[:, None], rtol=1e-5)
    assert float(env._log()["Curriculum/weight"]) == pytest.approx(scales.mean())
    assert float(env._log()["Curriculum/full_weight_share"]) == pytest.approx(0.25)  # one world of four at 1.0
    np.testing.assert_allclose(env.state_dict()["weight_scale"].numpy(), scales, rtol=1e-6)
    # The step's own update at a reset (what the graph runs): world 0 succeeded, world 3 fell; both reach MuJoCo.
    b = env.buf
    b.reset.assign(np.array([True, False, False, True]))
    b.success.assign(np.array([1, 0, 0, 0], dtype=np.int32))
    b.fell.assign(np.array([0, 0, 0, 1], dtype=np.int32))
    env._weight_assist()
    b.reset.zero_()
    scales += [cfg.weight_assist.step, 0.0, 0.0, -cfg.weight_assist.step]
    np.testing.assert_allclose(env.weight_scale.numpy(), scales, rtol=1e-6)
    for _ in range(30):
        env.step(torch.zeros(N, env.num_actions))
    force = env.sensor.total_force.numpy().reshape(N, -1, 3)
    np.testing.assert_allclose(np.abs(force[:, :, 2].sum(1)), mass.sum(1) * 9.81 * scales, rtol=0.03)
    # The evaluation's config carries the full weight.
    from kleiyn_newton.evaluation import eval_config

    assert not eval_config(cfg, num_envs=1, duration=1.0, terrain="climb_eval", commands={"v_z": (0.5, 0.5)}
                           ).weight_assist.enabled
