"""Policy evaluation: rollouts of a trained policy under fixed conditions, the paper's metrics, plots, a USD
recording and policy export. Used by play.py (and the analyses)."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import torch

from kleiyn_newton import terrain as T
from kleiyn_newton.cli import UserError
from kleiyn_newton.plotting import band, pyplot, save
from kleiyn_newton.tasks import EnvConfig
from kleiyn_newton.training import check_compatible, read_checkpoint

# -- conditions -----------------------------------------------------------------------------------------------------


def chimney_terrain(width: float, *, radius: float = 0.0, roughness: float | None = None, length: float | None = None,
                    seeds: tuple[int, ...] = (0,), cache: Path) -> Path:
    """An evaluation chimney (default: sharp corners, the last training level's roughness) as USD: one cell per
    wall-roughness seed in ``seeds``, side by side (the environment spreads its worlds over them alike)."""
    base = T.eval_cells()[0]
    cell = dataclasses.replace(
        base, width=width, radius=radius, roughness=base.roughness if roughness is None else roughness,
        length=length or base.length)
    from kleiyn_newton.assets.terrain import write_terrain_usd  # noqa: PLC0415

    name = f"terrain_chimney_w{width:.3f}_r{radius:.3f}_rough{cell.roughness:.3f}_len{cell.length:.2f}"
    if tuple(seeds) != (0,):
        name += "_seeds" + "-".join(str(s) for s in seeds)
    path = cache / f"{name}.usdc"
    if not path.is_file():
        try:
            write_terrain_usd(T.chimney_row([dataclasses.replace(cell, seed=s) for s in seeds], "eval_cell"), path)
        except ValueError as exc:  # e.g. too narrow for the torso even folded
            raise UserError(f"wall width {width} m: {exc}") from exc
    return path


def walk_reach(speeds, duration: float) -> float:
    """The farthest a walking episode can go from its start at its commanded speed: what its stairs cell is sized by."""
    return max(abs(v) for v in speeds) * duration


def stairs_cell_size(reach: float) -> float:
    """The side of stairs_terrain's cell for episodes that walk up to ``reach`` metres from its centre."""
    return 2.0 * math.ceil(reach + 1.0)


def stairs_terrain(kind: str, step: float, reach: float, *, cache: Path) -> Path:
    """A single walking evaluation cell of stairs (terrain.walk_eval_grid) as USD: ``stairs_up`` starts the robot
    in a pit to climb out of, ``stairs_down`` on a plateau to descend from. The cell reaches at least ``reach`` + 1 m
    from the start (the half width rounded up to whole metres), so that no episode walks off its edge's drop."""
    from kleiyn_newton.assets.terrain import write_terrain_usd  # noqa: PLC0415

    size = stairs_cell_size(reach)
    path = cache / f"terrain_walk_{kind}_step{step:.3f}_size{size:.0f}.usdc"
    if not path.is_file():
        write_terrain_usd(T.walk_eval_grid(kind, step, size), path)
    return path


def eval_config(train_cfg: EnvConfig, *, num_envs: int, duration: float, terrain: str, commands: dict,
                disturbances: bool = False, braced_starts: float = 0.0, boxes: bool = False) -> EnvConfig:
    """The training configuration turned into an evaluation: fixed terrain (as meshes; a chimney as the training's
    boxes if ``boxes``) and commands, no curriculum moves, no pushes or external wrench (unless ``disturbances``),
    climbs from the floor (the paper's start; a share ``braced_starts`` braced on the walls instead, whatever share
    the policy trained with); friction, masses and sensor noise as in training; the robot's full weight (no weight
    assist)."""
    cfg = copy.deepcopy(train_cfg)
    cfg.num_envs = num_envs
    cfg.episode_length_s = duration
    cfg.terrain = terrain
    cfg.fixed_radius = None
    cfg.wall_seeds, cfg.wall_widths = 1, None  # the chimney's own seeds and width, not the training grid's
    # The walls as specified, roughness included, whatever the policy was trained on; ``boxes``: as the training's
    # box approximation (its arc slabs and wall tiles), to tell what the policy learnt from the approximation.
    cfg.terrain_boxes = boxes
    cfg.commands = commands
    cfg.command_resample_s = duration + 1.0  # never resampled within the episode
    cfg.heading_gain = 0.0  # the yaw rate is commanded as given (0: straight ahead), not steered to a heading
    cfg.curriculum = dataclasses.replace(cfg.curriculum, mode="fixed", start_level=0)
    if hasattr(cfg, "braced_start_share"):  # the climbing task's
        cfg.braced_start_share = braced_starts
        cfg.weight_assist = dataclasses.replace(cfg.weight_assist, enabled=False)
    if not disturbances:
        cfg.randomization = dataclasses.replace(
            cfg.randomization, push_velocity=(0.0, 0.0), external_force=0.0, external_torque=0.0)
    return cfg


def set_commands(env, values: np.ndarray) -> None:
    """Per-world commands (worlds x commands), and the observations that carry them."""
    cmd = env.buf.command.numpy()
    cmd[:, : values.shape[1]] = values
    env.buf.command.assign(cmd)
    env._observations()


def load_policy(path: Path, env, train_cfg: dict, stochastic: bool = False):
    """The deterministic actor of a checkpoint (``stochastic``: sampling its action distribution, as training
    does), checked against the environment's observation sizes. The samples come from torch's global generator,
    seeded here with the environment's seed: an evaluation with sampled actions repeats, and each policy of a
    comparison draws the same noise whatever was evaluated before it."""
    from kleiyn_newton.training import Runner, cap_action_std  # noqa: PLC0415

    data = read_checkpoint(path)
    check_compatible(data, env, path)
    runner = Runner(env, train_cfg, None, env.device, meta={})
    runner.alg.load(data, None, True)
    # A run trained under a std cap samples, as at its last iteration, with that iteration's cap.
    cap_action_std(runner.alg.get_policy(), runner.std_cap_schedule, int(data.get("iter", 0)))
    actor = runner.get_inference_policy(env.device)
    if stochastic:
        torch.manual_seed(env.cfg.seed)
        return runner, lambda obs: actor(obs, stochastic_output=True)
    return runner, actor


# -- rollouts -------------------------------------------------------------------------------------------------------


def rollout(env, policy, steps: int, recorder=None, torques: bool = False) -> dict[str, np.ndarray]:
    """Run every world for ``steps`` control steps; returns (steps x worlds) traces and each world's first episode
    outcome. Only a world's first episode counts: after its first reset its later steps are masked out.
    ``torques`` also keeps the joint torques (steps x worlds x joints, control-period means, spec joint order)."""
    n = env.num_envs
    b = env.buf
    z, vz, vx, vy, wz, track = (np.zeros((steps, n)) for _ in range(6))
    tau = np.zeros((steps, n, b.torque.shape[1]), dtype=np.float32) if torques else None
    alive = np.ones((steps, n), dtype=bool)
    ended = np.full(n, -1)
    fell, success = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    z0 = b.base_pos.numpy()[:, 2].copy()
    cell0 = b.cell.numpy().copy()  # the cell of each world's first episode (the one that counts)
    obs = env.get_observations()
    tracking_term = "tracking_velocity" if "tracking_velocity" in env.terms else None
    with torch.inference_mode():
        for t in range(steps):
            obs, _, done, _ = env.step(policy(obs))
            # Post-physics, pre-reset values of this step: the reward kernel's raw terms and the episode flags.
            if tracking_term:
                track[t] = env.term_view(tracking_term).cpu().numpy()
            if tau is not None:
                tau[t] = b.torque.numpy()
            f, s, d = b.fell.numpy().astype(bool), b.success.numpy().astype(bool), done.cpu().numpy() > 0
            # State after the step; for a world that just reset it is its next episode's start, masked below.
            pos, vel = b.base_pos.numpy(), b.base_vel.numpy()
            lin = b.lin_vel_b.numpy()
            z[t], vz[t], vx[t], vy[t], wz[t] = pos[:, 2], vel[:, 2], lin[:, 0], lin[:, 1], b.ang_vel_b.numpy()[:, 2]
            first_end = (ended < 0) & d
            fell |= first_end & f
            success |= first_end & s
            alive[t] = ended < 0
            ended[first_end] = t
            if recorder is not None:
                recorder(t)
    # A world that ended at step t: its values at t are already the next episode's; keep the episode's last height.
    for w in np.flatnonzero(ended >= 0):
        alive[ended[w], w] = False
    return {"z": z, "vz": vz, "vx": vx, "vy": vy, "wz": wz, "track": track, "alive": alive, "ended": ended,
            "fell": fell, "success": success, "z0": z0, "cell0": cell0, "dt": env.step_dt, "tau": tau,
            "success_height": getattr(env.cfg, "success_height", math.inf)}


def speed_worlds(k: int, num_envs: int) -> np.ndarray:
    """The worlds that ran the k-th commanded speed of a condition (climb_condition, walk_condition): world
    k * num_envs + i runs episode i of speed k."""
    return np.arange(k * num_envs, (k + 1) * num_envs)


def climb_condition(ckpt: Path, train_env: EnvConfig, train_cfg: dict, width: float, speeds: list[float], *,
                    num_envs: int, duration: float, device: str, seed: int, wall_length: float | None = None,
                    radius: float = 0.0, roughness: float | None = None, disturbances: bool = False,
                    braced_starts: float = 0.0, boxes: bool = False, stochastic: bool = False, torques: bool = False,
                    wall_seeds: int = 1, first_wall_seed: int = 0, cache: Path):
    """One evaluation chimney of ``width`` (arc radius ``radius``, wall ``roughness``: chimney_terrain's defaults;
    meshes, or ``boxes`` as in training): ``num_envs`` episodes for every commanded speed, all in parallel (world
    k * num_envs + i runs episode i of speed k), from the floor or, a share ``braced_starts`` of them, braced on the
    walls; ``stochastic``: actions sampled as in training. ``wall_seeds`` > 1: that many chimneys of the same width,
    each with its own wall roughness (seeds first_wall_seed, first_wall_seed + 1, ...), every speed's episodes shared
    alike between them (trace["cell0"]: each episode's chimney). Returns (env, runner, trace)."""
    if wall_seeds < 1 or num_envs % wall_seeds:
        raise UserError(f"{num_envs} episodes per condition cannot be shared alike between {wall_seeds} wall seeds")
    n = num_envs * len(speeds)
    terrain = str(chimney_terrain(width, radius=radius, roughness=roughness, length=wall_length,
                                  seeds=tuple(range(first_wall_seed, first_wall_seed + wall_seeds)), cache=cache))
    cfg = eval_config(train_env, num_envs=n, duration=duration, terrain=terrain,
                      commands={"v_z": (min(speeds), max(speeds))}, disturbances=disturbances,
                      braced_starts=braced_starts, boxes=boxes)
    command = np.repeat(np.asarray(speeds, dtype=np.float32), num_envs)[:, None]
    return _run_condition(cfg, f"wall {width:.2f} m", ckpt, train_cfg, command, device=device, seed=seed,
                          stochastic=stochastic, torques=torques)


def walk_condition(ckpt: Path, train_env: EnvConfig, train_cfg: dict, speeds: list[float], *, num_envs: int,
                   duration: float, device: str, seed: int, ground: str = "flat", step_height: float = 0.15,
                   disturbances: bool = False, stochastic: bool = False, torques: bool = False, cache: Path,
                   recorder=None):
    """``num_envs`` walking episodes for every commanded forward speed, all in parallel (world k * num_envs + i runs
    episode i of speed k), on flat ground or on stairs (``ground`` stairs_up or stairs_down, risers ``step_height``
    high); ``recorder(env, t)``, if given, after every step t. Returns (env, runner, trace, commands: worlds x (v_x,
    v_y, omega_z))."""
    n = num_envs * len(speeds)
    stairs = ground.startswith("stairs")
    reach = walk_reach(speeds, duration)
    terrain = str(stairs_terrain(ground, step_height, reach, cache=cache)) if stairs else "flat"
    cfg = eval_config(train_env, num_envs=n, duration=duration, terrain=terrain,
                      commands={"v_x": (min(speeds), max(speeds)), "v_y": (0.0, 0.0), "omega_z": (0.0, 0.0)},
                      disturbances=disturbances)
    where = f"{ground} ({step_height * 1000:.0f} mm risers)" if stairs else "flat ground"
    command = np.c_[np.repeat(np.asarray(speeds, dtype=np.float32), num_envs), np.zeros((n, 2), dtype=np.float32)]
    return *_run_condition(cfg, where, ckpt, train_cfg, command, device=device, seed=seed, stochastic=stochastic,
                           torques=torques, recorder=recorder), command


def _run_condition(cfg: EnvConfig, where: str, ckpt: Path, train_cfg: dict, command: np.ndarray, *, device: str,
                   seed: int, stochastic: bool, torques: bool, recorder=None):
    """commanded_policy's worlds, rolled out for cfg's duration (``recorder(env, t)`` after every step t). Returns
    (env, runner, trace)."""
    env, runner, policy = commanded_policy(cfg, where, ckpt, train_cfg, command, device=device, seed=seed,
                                           stochastic=stochastic)
    step = None if recorder is None else (lambda t: recorder(env, t))  # noqa: E731
    return env, runner, rollout(env, policy, round(cfg.episode_length_s / cfg.sim.control_dt), recorder=step,
                                torques=torques)


def commanded_policy(cfg: EnvConfig, where: str, ckpt: Path, train_cfg: dict, command: np.ndarray, *, device: str,
                     seed: int, stochastic: bool = False):
    """Build the evaluation ``cfg``'s worlds (``where``: what to call them in the progress line), load the policy
    into them and command each world its row of ``command``. Returns (env, runner, policy)."""
    from kleiyn_newton.cli import heartbeat  # noqa: PLC0415
    from kleiyn_newton.env import KleiynEnv  # noqa: PLC0415

    cfg.seed = seed
    print(f"{where}: {cfg.num_envs} worlds on {device} ...", flush=True)
    with heartbeat("building the environment"):
        env = KleiynEnv(cfg, device)
    runner, policy = load_policy(ckpt, env, train_cfg, stochastic)
    set_commands(env, command)
    return env, runner, policy


def tracking_score(tr: dict, rows: np.ndarray) -> float:
    """The paper's tracking score: the mean of the tracking-velocity term f(x, 0.01) over the episodes' steps."""
    track = np.where(tr["alive"][:, rows], tr["track"][:, rows], np.nan)
    return float(np.nanmean(track))


def velocity_error_integral(tr: dict, rows: np.ndarray, vz_ref: float) -> float:
    """The r ablation's measure: the integral over an episode of (v_z - v_z_ref)^2 dt, mean over episodes. An
    episode that ends early (a fall, or success) counts only its own steps."""
    err = np.where(tr["alive"][:, rows], (tr["vz"][:, rows] - vz_ref) ** 2, 0.0)
    return float(err.sum(axis=0).mean() * tr["dt"])


def vz_spike(tr: dict, rows: np.ndarray, q: float = 95.0) -> float | None:
    """How far the upward velocity spikes rise above the climb's typical speed (the paper's waist model shows
    sharper ones at the stance-to-swing transitions): per episode the q-th percentile of v_z over its steps less
    their median, averaged over the episodes (None without steps)."""
    spikes = []
    for w in rows:
        vz = tr["vz"][tr["alive"][:, w], w]
        if vz.size:
            spikes.append(np.percentile(vz, q) - np.median(vz))
    return float(np.mean(spikes)) if spikes else None


def torque_stats(tr: dict, rows: np.ndarray) -> dict[str, np.ndarray]:
    """Per joint: the mean of |tau| over the episodes' steps and its peak (the largest |tau| of any step)."""
    mag = _alive_torque_magnitudes(tr, rows)
    return {"mean": mag.mean(axis=0), "peak": mag.max(axis=0)}


def _alive_torque_magnitudes(tr: dict, rows: np.ndarray) -> np.ndarray:
    """|tau| of the episodes' steps of the worlds in ``rows`` (alive steps x joints)."""
    return np.abs(tr["tau"][:, rows])[tr["alive"][:, rows]]


def joint_load(tr: dict, rows: np.ndarray, joints=None) -> dict[str, dict]:
    """Per joint, how hard its motor works over the episodes' steps (the real robot's motors overheated, paper):
    mean and peak |tau| [N m], the mean over the motor's rated (continuous) torque, and the share of steps at 95 % of
    its peak torque or more. ``joints``: the actuated joints of the spec, in torque order (default robot.SPEC's)."""
    from kleiyn_newton import robot  # noqa: PLC0415

    joints = joints or robot.SPEC.actuated_joints
    stats, mag = torque_stats(tr, rows), _alive_torque_magnitudes(tr, rows)
    out = {}
    for k, j in enumerate(joints):
        mean = stats["mean"][k]
        out[j.name] = {"mean_nm": float(mean), "peak_nm": float(stats["peak"][k]),
                       "mean_over_rated": float(mean / j.motor.rated_torque),
                       "share_at_peak": float(np.mean(mag[:, k] >= 0.95 * j.motor.peak_torque))}
    return out


# An episode counts towards the mean climbing speed once it gained this much height over its start: below it, a
# settling bump in the first steps after the spawn (a few cm in tens of ms) would read as metres per second.
CLIMB_MIN_GAIN_M = 0.3


def _tracking_score_or_none(tr: dict, rows: np.ndarray) -> float | None:
    """tracking_score, or None where the rows have no scored step (no rows, or a task without the tracking term)."""
    return tracking_score(tr, rows) if np.isfinite(tr["track"][:, rows][tr["alive"][:, rows]]).any() else None


def climb_metrics(tr: dict, rows: np.ndarray) -> dict:
    """The paper's climbing metrics over the worlds in ``rows``. The climbing speed is each episode's height gain
    by its highest point (3 m once it succeeded) over the time it took, averaged over the episodes that gained at
    least ``CLIMB_MIN_GAIN_M`` (None if none did). Where the falls happen: the mean highest waist of the episodes
    that fell and the mean time they fell at (None without falls). The tracking score's f is unbounded below (its
    -0.6 x^2 term), so the steps of one fall from high up can outweigh every other episode: the score of the episodes
    that did not fall comes beside it (None if all fell)."""
    dt, h = tr["dt"], tr["success_height"]
    alive = tr["alive"][:, rows]
    z = np.where(alive, tr["z"][:, rows], -np.inf)
    success, fell = tr["success"][rows], tr["fell"][rows]
    t_end = (tr["ended"][rows] + 1) * dt
    max_z = np.maximum(z.max(0), tr["z0"][rows])
    max_z = np.where(success, np.maximum(max_z, h), max_z)
    t_max = (np.argmax(z, axis=0) + 1) * dt
    t_climb = np.where(success, t_end, t_max)
    gain = max_z - tr["z0"][rows]
    climbed = gain >= CLIMB_MIN_GAIN_M
    speed = gain[climbed] / np.maximum(t_climb[climbed], dt)
    return {
        "episodes": int(len(rows)),
        "success_rate": float(success.mean()),
        "max_height_m": float(max_z.mean()),
        "time_to_3m_s": float(t_end[success].mean()) if success.any() else None,
        "mean_climb_speed_mps": float(speed.mean()) if climbed.any() else None,
        "climbed": int(climbed.sum()),
        "tracking_score": _tracking_score_or_none(tr, rows),
        "tracking_score_without_falls": _tracking_score_or_none(tr, rows[~fell]),
        "falls": int(fell.sum()),
        "fall_height_m": float(max_z[fell].mean()) if fell.any() else None,
        "time_to_fall_s": float(t_end[fell].mean()) if fell.any() else None,
    }


def walk_metrics(tr: dict, rows: np.ndarray, command: np.ndarray) -> dict:
    alive = tr["alive"][:, rows]
    ex = tr["vx"][:, rows] - command[rows, 0]
    ey = tr["vy"][:, rows] - command[rows, 1]
    ez = tr["wz"][:, rows] - command[rows, 2]
    err = np.where(alive, np.sqrt(ex**2 + ey**2), np.nan)
    yaw = np.where(alive, np.abs(ez), np.nan)
    vx = np.where(alive, tr["vx"][:, rows], np.nan)
    return {
        "episodes": int(len(rows)),
        "velocity_tracking_error_mps": float(np.nanmean(err)),
        "yaw_rate_error_radps": float(np.nanmean(yaw)),
        "mean_forward_speed_mps": float(np.nanmean(vx)),
        "falls": int(tr["fell"][rows].sum()),
        "fall_rate": float(tr["fell"][rows].mean()),
    }


STAIRS_SUCCESS_STEPS = 3  # risers an episode must climb (or descend) without falling to count as over the stairs


def stairs_metrics(tr: dict, rows: np.ndarray, step: float, up: bool) -> dict:
    """Over stairs of ``step`` risers: how many risers each episode's waist rose (``up``) or fell by, at most, and
    the share of episodes that crossed STAIRS_SUCCESS_STEPS of them without a fall."""
    alive = tr["alive"][:, rows]
    rise = np.where(alive, tr["z"][:, rows] - tr["z0"][rows], np.nan) * (1.0 if up else -1.0)
    crossed = np.maximum(np.nan_to_num(np.nanmax(rise, axis=0), nan=0.0), 0.0) / step
    success = (crossed >= STAIRS_SUCCESS_STEPS - 0.5) & ~tr["fell"][rows]  # half a riser of slack for the stance
    return {"step_height_m": step, "steps_crossed": float(crossed.mean()), "stairs_success_rate": float(success.mean())}


# -- plots ----------------------------------------------------------------------------------------------------------


def plot_climb(groups: list[tuple[str, dict, np.ndarray, float]], path: Path) -> Path:
    """z(t) and v_z(t) (median and interquartile band over episodes) per condition, as the paper's figures."""
    plt = pyplot()
    fig, (ax_z, ax_v) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(1, len(groups))))
    for (label, tr, rows, vz_ref), color in zip(groups, colors):
        t = (np.arange(tr["z"].shape[0]) + 1) * tr["dt"]
        alive = tr["alive"][:, rows]
        band(ax_z, t, tr["z"][:, rows], alive, label, color)
        band(ax_v, t, tr["vz"][:, rows], alive, label, color)
        ax_v.axhline(vz_ref, color=color, linestyle=":", linewidth=1)
    ax_z.axhline(3.0, color="k", linestyle="--", linewidth=0.8)
    ax_z.set_ylabel("waist height z [m]")
    ax_v.set_ylabel("vertical velocity v_z [m/s]")
    ax_v.set_xlabel("time [s]")
    ax_z.legend(fontsize=8, loc="upper left")
    ax_z.grid(alpha=0.3)
    ax_v.grid(alpha=0.3)
    return save(fig, path)


def plot_walk(groups: list[tuple[str, dict, np.ndarray, np.ndarray]], path: Path, heights: bool = False) -> Path:
    """Commanded against actual v_x per condition (median and interquartile band over episodes); ``heights`` (on
    stairs) adds the waist's height over its start, z(t) - z(0)."""
    plt = pyplot()
    fig, axes = plt.subplots(2 if heights else 1, 1, figsize=(8, 6.5 if heights else 4), sharex=True, squeeze=False)
    ax = axes[0, 0]
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(1, len(groups))))
    for (label, tr, rows, command), color in zip(groups, colors):
        t = (np.arange(tr["vx"].shape[0]) + 1) * tr["dt"]
        band(ax, t, tr["vx"][:, rows], tr["alive"][:, rows], f"actual, {label}", color)
        ax.axhline(command[rows[0], 0], color=color, linestyle=":", linewidth=1.2, label=f"commanded, {label}")
        if heights:
            band(axes[1, 0], t, tr["z"][:, rows] - tr["z0"][rows], tr["alive"][:, rows], label, color)
    ax.set_ylabel("forward velocity v_x [m/s]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if heights:
        axes[1, 0].set_ylabel("waist height over its start [m]")
        axes[1, 0].grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    return save(fig, path)


# -- recording and export -------------------------------------------------------------------------------------------


class UsdRecorder:
    """A USD animation of an environment's worlds (Newton's ViewerUSD: any USD viewer opens it)."""

    def __init__(self, env, path: Path):
        from newton.viewer import ViewerUSD  # noqa: PLC0415

        self.env = env
        self.viewer = ViewerUSD(output_path=str(path), fps=round(1.0 / env.step_dt), num_frames=None)
        self.viewer.set_model(env.world.model)
        self.path = path

    def __call__(self, t: int):
        self.viewer.begin_frame((t + 1) * self.env.step_dt)
        self.viewer.log_state(self.env.world.state_0)
        self.viewer.end_frame()

    def close(self) -> Path:
        self.viewer.close()
        return self.path


def record_video(env, policy, steps: int, path: Path) -> Path | None:
    """An MP4 through Newton's OpenGL viewer, headless (needs pyglet, imageio with ffmpeg, and an EGL driver, as on
    the GPU machine); returns None, with the reason printed, where that is not available."""
    try:
        import imageio.v2 as imageio  # noqa: PLC0415
        import pyglet  # noqa: PLC0415

        pyglet.options["headless"] = True
        from newton.viewer import ViewerGL  # noqa: PLC0415

        viewer = ViewerGL(width=960, height=540, headless=True)
    except Exception as exc:  # noqa: BLE001  (no GL stack here: skip the video, keep everything else)
        print(f"no video: headless OpenGL rendering is not available here ({type(exc).__name__}: {exc})")
        return None
    viewer.set_model(env.world.model)
    obs = env.get_observations()
    writer = imageio.get_writer(str(path), fps=round(1.0 / env.step_dt))
    with torch.inference_mode():
        for t in range(steps):
            obs, *_ = env.step(policy(obs))
            viewer.begin_frame((t + 1) * env.step_dt)
            viewer.log_state(env.world.state_0)
            viewer.end_frame()
            writer.append_data(viewer.get_frame().numpy())
    writer.close()
    viewer.close()
    return path


def export_policy(runner, kind: str, path: Path) -> Path:
    """The actor with its observation normaliser, deterministic: ``onnx`` (one file, dynamic batch dimension,
    input "obs", output "actions") or ``jit`` (TorchScript)."""
    policy = runner.alg.get_policy()
    if kind == "jit":
        model = policy.as_jit().to("cpu").eval()
        torch.jit.script(model).save(str(path))
        return path
    model = policy.as_onnx(verbose=False).to("cpu").eval()
    torch.onnx.export(
        model, model.get_dummy_inputs(), str(path), export_params=True, opset_version=18, dynamo=False,
        input_names=["obs"], output_names=["actions"], dynamic_axes={"obs": {0: "batch"}, "actions": {0: "batch"}},
    )
    return path


def write_json(path: Path, data) -> Path:
    path.write_text(json.dumps(data, indent=2))
    return path
