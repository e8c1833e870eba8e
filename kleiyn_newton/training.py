"""Training plumbing shared by train.py and play.py: the rsl-rl configuration, config files and overrides, run
directories, checkpoints (atomic, resumable, self-describing) and a runner with a one-line console log."""

from __future__ import annotations

import ast
import contextlib
import copy
import dataclasses
import io
import json
import math
import os
import statistics
import time
from pathlib import Path
from typing import Any

import torch
from rsl_rl.runners import OnPolicyRunner

from kleiyn_newton.cli import UserError
from kleiyn_newton.paths import RUN_CONFIG_FILE
from kleiyn_newton.tasks import TASKS, EnvConfig
from kleiyn_newton.tasks.config import ControlConfig, CurriculumConfig, NoiseConfig, RandomizationConfig
from kleiyn_newton.tasks.climb import WeightAssistConfig
from kleiyn_newton.world import SimConfig


def default_train_cfg(task: str) -> dict:
    """rsl-rl 5.5.1 OnPolicyRunner configuration: PPO with separate actor and critic MLPs (512-256-128, ELU),
    empirical observation normalisation per model, adaptive learning rate. The actor reads the proprioceptive
    ``policy`` group only; the critic reads it plus the privileged ``critic`` group (asymmetric actor-critic)."""
    return {
        "num_steps_per_env": 24,
        "save_interval": 100,
        "max_iterations": 1500,
        "obs_groups": {"actor": ["policy"], "critic": ["policy", "critic"]},
        "run_name": task,
        "logger": "tensorboard",
        "check_for_nan": True,
        # Ours, not rsl-rl's: [std_from, std_to, it_from, it_to] caps the actor's action std, linearly from std_from
        # at iteration it_from to std_to at it_to (held outside), so that the policy's mean has to take over what
        # the sampled noise did (see std_cap_at). None: no cap beyond distribution_cfg.std_range.
        "std_cap_schedule": None,
        # Ours: the run's total PPO iterations across resumes (train.py stops a chunk there; max_iterations counts
        # each call's own), so that an ablation's arms, trained in chunks of wall-clock time, get equal budgets.
        # None: no total.
        "iteration_budget": None,
        "algorithm": {
            "class_name": "PPO",
            "optimizer": "adam",
            "learning_rate": 1.0e-3,
            "schedule": "adaptive",
            "desired_kl": 0.01,
            "num_learning_epochs": 5,
            "num_mini_batches": 4,
            "clip_param": 0.2,
            "gamma": 0.99,
            "lam": 0.95,
            "value_loss_coef": 1.0,
            "use_clipped_value_loss": True,
            "entropy_coef": 0.01,
            "max_grad_norm": 1.0,
        },
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": [512, 256, 128],
            "activation": "elu",
            "obs_normalization": True,
            # std_range: rsl-rl's own default, spelled out so that a floor can be set (--set
            # train.actor.distribution_cfg.std_range=(0.25,1e6)): a floor keeps the policy exploring.
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 1.0, "std_type": "scalar",
                                 "std_range": [1e-6, 1e6]},
        },
        "critic": {
            "class_name": "MLPModel",
            "hidden_dims": [512, 256, 128],
            "activation": "elu",
            "obs_normalization": True,
        },
    }


def std_cap_at(schedule, iteration: int) -> float:
    """The action std's cap at a PPO iteration under ``std_cap_schedule`` [std_from, std_to, it_from, it_to]."""
    std_from, std_to, it_from, it_to = check_std_cap_schedule(schedule)
    if iteration <= it_from:
        return std_from
    if iteration >= it_to:
        return std_to
    return std_from + (std_to - std_from) * (iteration - it_from) / (it_to - it_from)


def check_std_cap_schedule(schedule) -> tuple[float, float, int, int]:
    text = "train.std_cap_schedule must be [std_from, std_to, it_from, it_to] with positive stds and it_from < it_to"
    try:
        std_from, std_to, it_from, it_to = schedule
        std_from, std_to = float(std_from), float(std_to)
    except (TypeError, ValueError) as exc:
        raise UserError(f"{text}, got {schedule!r}") from exc
    if not (std_from > 0 and std_to > 0 and isinstance(it_from, int) and isinstance(it_to, int) and it_from < it_to):
        raise UserError(f"{text}, got {schedule!r}")
    return std_from, std_to, it_from, it_to


def cap_action_std(actor, schedule, iteration: int) -> None:
    """Set the upper end of the actor's std clamp (rsl-rl's GaussianDistribution.std_range, scalar or log) to the
    schedule's cap at ``iteration``; the clamp is applied at every distribution update, rollout and PPO update."""
    if schedule is None:
        return
    dist = actor.distribution
    cap = std_cap_at(schedule, iteration)
    dist.std_range[1] = cap
    dist.log_std_range[1] = math.log(cap)


# -- configs as files -------------------------------------------------------------------------------------------


def env_config_to_dict(cfg: EnvConfig) -> dict:
    return dataclasses.asdict(cfg)


def config_changes(before: dict, after: dict, prefix: str = "") -> list[str]:
    """``key: old -> new`` for every leaf that differs between two nested config dicts (keys of either), dotted as
    train.py's --set spells them (``env.rewards.stumble``); a key one side lacks reads as None there. Tuples and lists
    compare alike: a saved config.json holds as a list what the live config holds as a tuple."""
    out = []
    for key in sorted(set(before) | set(after), key=str):
        old, new = before.get(key), after.get(key)
        name = f"{prefix}{key}"
        if isinstance(old, dict) and isinstance(new, dict):
            out += config_changes(old, new, name + ".")
        elif _lists(old) != _lists(new):
            out.append(f"{name}: {old!r} -> {new!r}")
    return out


_NESTED = {"control": ControlConfig, "randomization": RandomizationConfig, "noise": NoiseConfig,
           "curriculum": CurriculumConfig, "sim": SimConfig, "weight_assist": WeightAssistConfig}


def _lists(value):
    return [_lists(v) for v in value] if isinstance(value, (list, tuple)) else value


def _tuples(value):
    return tuple(value) if isinstance(value, list) else value


# What a run saved before a config key existed ran with, where that differs from the key's default today: such a
# run resumes as it was trained (an absent key otherwise takes today's default).
VALUES_BEFORE_KEY_EXISTED = {
    "terrain_boxes": False,  # the climbing task ran on the chimney's meshes
    "terrain_box_tile": 0.0,
    "terrain_box_arc_segments": 12,
    "heading_gain": 0.0,  # the walking task drew its yaw-rate command
}


def env_config_from_dict(data: dict) -> EnvConfig:
    """Rebuild a task's config tree from its JSON form (lists back to tuples where the dataclass has tuples)."""
    data = dict(data)
    task = data.get("task")
    if task not in TASKS:
        raise UserError(f"config names unknown task {task!r}")
    cls = TASKS[task]
    data = {**VALUES_BEFORE_KEY_EXISTED, **data}
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        if key not in names:
            raise UserError(f"config has unknown field {key!r} for task {task!r}")
        if key in _NESTED:
            sub = _NESTED[key]
            sub_names = {f.name for f in dataclasses.fields(sub)}
            unknown = set(value) - sub_names
            if unknown:
                raise UserError(f"config has unknown field(s) {sorted(unknown)} in {key!r}")
            value = sub(**{k: _tuples(v) for k, v in value.items()})
        elif key == "commands":
            value = {k: tuple(v) for k, v in value.items()}
        else:
            value = _tuples(value)  # e.g. braced_start_height
        kwargs[key] = value
    return cls(**kwargs)


def parse_value(text: str) -> Any:
    """A command-line value: a Python literal (number, bool, None, list, tuple, dict) or else the string itself."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        lowered = text.lower()
        if lowered in ("true", "false"):
            return lowered == "true"
        if lowered in ("none", "null"):
            return None
        return text


def apply_overrides(env_cfg: EnvConfig, train_cfg: dict, overrides: list[str]) -> None:
    """Apply ``env.a.b=value`` / ``train.a.b=value`` overrides in place; any field of either tree."""
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep:
            raise UserError(f"bad override {item!r}: expected KEY=VALUE, e.g. env.curriculum.mode=schedule")
        root, _, path = key.partition(".")
        if root not in ("env", "train") or not path:
            raise UserError(f"bad override {item!r}: KEY starts with env. or train.")
        parts = path.split(".")
        node: Any = env_cfg if root == "env" else train_cfg
        for part in parts[:-1]:
            node = _child(node, part, item)
        _set(node, parts[-1], parse_value(text), item)


def _child(node, name, item):
    if isinstance(node, dict):
        if name not in node:
            raise UserError(f"bad override {item!r}: no field {name!r}")
        return node[name]
    if not dataclasses.is_dataclass(node) or name not in {f.name for f in dataclasses.fields(node)}:
        raise UserError(f"bad override {item!r}: no field {name!r}")
    return getattr(node, name)


def _set(node, name, value, item):
    if isinstance(node, dict):
        if name not in node and not _open_dict(node):
            raise UserError(f"bad override {item!r}: no field {name!r}")
        if isinstance(node.get(name), float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        node[name] = value
        return
    fields = {f.name: f for f in dataclasses.fields(node)} if dataclasses.is_dataclass(node) else {}
    if name not in fields:
        raise UserError(f"bad override {item!r}: no field {name!r}")
    current = getattr(node, name)
    if dataclasses.is_dataclass(current):
        raise UserError(f"bad override {item!r}: {name!r} is a group; set one of its fields")
    if isinstance(current, tuple) and isinstance(value, list):
        value = tuple(value)
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    setattr(node, name, value)


def _open_dict(node: dict) -> bool:
    """Reward weights and command ranges are maps whose keys may be added (the env validates the names)."""
    return all(isinstance(v, (int, float)) for v in node.values()) or all(isinstance(v, tuple) for v in node.values())


def device_names(device: str, processes: int) -> list[str]:
    """What each of a run's processes trains on, for its config.json: "cpu", or the card's name (under torchrun the
    ranks of one host use cuda:0 .. cuda:K-1, as train.py requires; of several hosts, this host's are named)."""
    if device == "cpu":
        return ["cpu"] * processes
    if processes == 1:
        return [torch.cuda.get_device_name(torch.device(device))]
    local = int(os.environ.get("LOCAL_WORLD_SIZE", processes))
    return [torch.cuda.get_device_name(k) for k in range(local)]


def save_config(run_dir: Path, env_cfg: EnvConfig, train_cfg: dict, extra: dict | None = None) -> Path:
    path = run_dir / RUN_CONFIG_FILE
    data = {"env": env_config_to_dict(env_cfg), "train": train_cfg, **(extra or {})}
    atomic_write_text(path, json.dumps(data, indent=2, default=str))
    return path


def load_config(run_dir: Path) -> tuple[EnvConfig, dict]:
    path = run_dir / RUN_CONFIG_FILE
    if not path.is_file():
        raise UserError(f"no {RUN_CONFIG_FILE} in {run_dir}: not a kleiyn-newton run directory")
    try:
        data = json.loads(path.read_text())
        env_cfg = env_config_from_dict(data["env"])
        # Keys added to the defaults since the run was made get their defaults (which equal what it ran with).
        return env_cfg, _with_missing_keys(data["train"], default_train_cfg(env_cfg.task))
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise UserError(f"cannot read {path}: {exc}") from exc


def _with_missing_keys(cfg: dict, defaults: dict) -> dict:
    out = dict(cfg)
    for key, value in defaults.items():
        if key not in out:
            out[key] = value
        elif isinstance(value, dict) and isinstance(out[key], dict):
            out[key] = _with_missing_keys(out[key], value)
    return out


def atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


# -- checkpoints ----------------------------------------------------------------------------------------------------


def load_task_config(ckpt: Path, task: str) -> tuple[EnvConfig, dict]:
    """load_config of the checkpoint's run, refused unless that run trained ``task`` (an analysis of one task)."""
    train_env, train_cfg = load_config(ckpt.parent)
    if train_env.task != task:
        noun = {"climb": "climbing", "walk": "walking"}[task]
        raise UserError(f"{ckpt} is a {train_env.task!r} policy, not a {noun} one")
    return train_env, train_cfg


def find_checkpoint(path: str | Path) -> Path:
    """A checkpoint file, or the latest ``model_<iteration>.pt`` of a run directory."""
    return list_checkpoints(path)[-1]


def list_checkpoints(path: str | Path) -> list[Path]:
    """A run directory's ``model_<iteration>.pt`` files in the order of their iterations, or a checkpoint file alone."""
    path = Path(path)
    if path.is_dir():
        found = sorted(path.glob("model_*.pt"), key=checkpoint_iteration)
        if not found:
            raise UserError(f"no checkpoint (model_*.pt) in {path}")
        return found
    if not path.is_file():
        raise UserError(f"checkpoint not found: {path}")
    return [path]


def checkpoint_iteration(path: Path) -> int:
    """The iteration in a checkpoint's name (model_<iteration>.pt), -1 for another name."""
    try:
        return int(path.stem.split("_")[-1])
    except ValueError:
        return -1


def read_checkpoint(path: Path) -> dict:
    try:
        data = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises many kinds (pickle, zip, EOF) for a damaged file
        raise UserError(f"cannot read checkpoint {path}: {type(exc).__name__}: {exc}".splitlines()[0]) from exc
    if not isinstance(data, dict) or "actor_state_dict" not in data:
        raise UserError(f"{path} is not an rsl-rl checkpoint (no actor_state_dict)")
    return data


def checkpoint_obs_dims(data: dict) -> dict[str, int]:
    """Input sizes of the actor and critic stored in a checkpoint (their normalisers' mean vectors)."""
    dims = {}
    for model in ("actor", "critic"):
        state = data.get(f"{model}_state_dict", {})
        means = [v for k, v in state.items() if k.endswith("obs_normalizer._mean")]
        first = [v for k, v in state.items() if k.endswith(".weight") and v.ndim == 2]
        if means:
            dims[model] = int(means[0].numel())
        elif first:
            dims[model] = int(first[0].shape[1])
    return dims


def check_compatible(data: dict, env, path: Path) -> None:
    """The checkpoint's actor and critic must read observations of this environment's sizes."""
    dims = checkpoint_obs_dims(data)
    expected = {"actor": env.policy_layout["commands"].stop, "critic": env.policy_layout["commands"].stop + 58}
    for model, size in dims.items():
        if size != expected[model]:
            raise UserError(
                f"checkpoint {path} was trained on {model} observations of size {size}, but task "
                f"{env.cfg.task!r} gives {expected[model]}: wrong task or robot variant?"
            )


def actor_output_keys(actor_state: dict) -> list[str]:
    """The actor's per-action tensors: its last layer's weight and bias (the highest-numbered ``mlp.N``) and the
    action distribution's parameters (its std)."""
    layers = [k for k in actor_state if k.startswith("mlp.") and k.endswith(".weight")]
    if not layers:
        raise UserError("the checkpoint's actor has no mlp layers")
    last = max(layers, key=lambda k: int(k.split(".")[1])).rsplit(".", 1)[0]
    return [f"{last}.weight", f"{last}.bias"] + [k for k in actor_state if k.startswith("distribution.")]


def checkpoint_num_actions(actor_state: dict) -> int:
    """How many joints a checkpoint's actor acts on (its last layer's outputs)."""
    return int(actor_state[actor_output_keys(actor_state)[1]].numel())


def drop_locked_actions(data: dict, spec_joint_dof: tuple[int, ...]) -> dict:
    """A checkpoint of the 13-joint robot for the variant that locks some of them (train.py --resume RUN --no-waist):
    the actor's action outputs of the locked joints, their std and their Adam moments dropped, the others reordered
    to the variant's joint order (``RobotIndex.spec_joint_dof``: each spec slot's joint, -1 where locked), so that
    every remaining joint acts as before. Observations keep the spec's 13-slot layout in both variants (a locked
    slot reads zero), so the inputs and the critic are unchanged. Returns a new dict; ``data`` is left as it is."""
    actor = data["actor_state_dict"]
    keys = actor_output_keys(actor)
    full = checkpoint_num_actions(actor)
    if full != len(spec_joint_dof):
        raise UserError(f"the checkpoint's actor has {full} actions, the robot spec {len(spec_joint_dof)} joints")
    kept = sorted((d, s) for s, d in enumerate(spec_joint_dof) if d >= 0)
    rows = torch.tensor([s for _, s in kept])
    out = copy.copy(data)
    out["actor_state_dict"] = {k: (v.index_select(0, rows) if k in keys else v) for k, v in actor.items()}
    if "optimizer_state_dict" in data:
        opt = copy.deepcopy(data["optimizer_state_dict"])
        shapes = {tuple(actor[k].shape) for k in keys}
        sliced = 0
        for state in opt["state"].values():
            for name, v in state.items():
                if torch.is_tensor(v) and v.ndim >= 1 and tuple(v.shape) in shapes:
                    state[name] = v.index_select(0, rows)
                    sliced += 1
        if sliced != 2 * len(keys):  # Adam: exp_avg and exp_avg_sq per per-action tensor
            raise UserError(f"cannot tell the actor's per-action tensors in the optimiser state ({sliced} matched)")
        out["optimizer_state_dict"] = opt
    return out


def drop_empty_episode_means(step_logs: list[dict]) -> None:
    """In place, once per iteration: remove the episode means of the steps at which no world had yet finished an
    episode (the env's EPISODES_LOGGED count is 0), and the count itself, so that rsl-rl averages real episodes
    only (one host read for the iteration's counts)."""
    from kleiyn_newton.env import EPISODE_MEAN_PREFIXES, EPISODES_LOGGED  # noqa: PLC0415

    counted = [(e, e.pop(EPISODES_LOGGED)) for e in step_logs if EPISODES_LOGGED in e]
    if not counted:
        return
    empty = (torch.stack([torch.as_tensor(c) for _, c in counted]) == 0).tolist()
    for (e, _), none in zip(counted, empty):
        if none:
            for key in [k for k in e if k.startswith(EPISODE_MEAN_PREFIXES)]:
                del e[key]


class TimeLimitReached(Exception):
    """Raised after the iteration that passes the runner's deadline (train.py --time-limit)."""


class Terminated(Exception):
    """Raised after the iteration in which the process was asked to stop (``Runner.stop_requested``: train.py sets it
    on SIGTERM, a job scheduler's or ``kill``'s stop), so that the run ends on an iteration boundary with a
    checkpoint, as at its time limit."""


class Runner(OnPolicyRunner):
    """rsl-rl's OnPolicyRunner with atomic checkpoint writes, checkpoints that carry the run's configuration, and a
    one-line console summary per iteration (``verbose`` keeps rsl-rl's full block)."""

    def __init__(self, env, train_cfg: dict, log_dir: str | None, device: str, *, meta: dict, verbose: bool = False,
                 deadline: float | None = None):
        cfg = copy.deepcopy(train_cfg)
        cfg.pop("max_iterations", None)
        self.std_cap_schedule = cfg.pop("std_cap_schedule", None)
        cfg.pop("iteration_budget", None)  # train.py's
        super().__init__(env, cfg, log_dir=log_dir, device=device)
        self.meta = meta
        self.verbose = verbose
        self.deadline = deadline  # time.time() after which learn() stops (TimeLimitReached) after logging
        self.stop_requested = False  # set from a signal handler: learn() stops (Terminated) after logging
        self._wrap_logger()

    def _configure_multi_gpu(self) -> None:
        """rsl-rl's, and on the CPU the same over gloo (NCCL needs GPUs): ``torchrun --nproc_per_node=K train.py
        --device cpu`` runs K processes that synchronise as K GPUs would, which is how the tests check that path."""
        if self.device != "cpu" or int(os.getenv("WORLD_SIZE", "1")) <= 1:
            super()._configure_multi_gpu()
            return
        self.gpu_world_size = int(os.environ["WORLD_SIZE"])
        self.is_distributed = True
        self.gpu_local_rank = int(os.getenv("LOCAL_RANK", "0"))
        self.gpu_global_rank = int(os.getenv("RANK", "0"))
        self.cfg["multi_gpu"] = {"global_rank": self.gpu_global_rank, "local_rank": self.gpu_local_rank,
                                 "world_size": self.gpu_world_size}
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="gloo", rank=self.gpu_global_rank,
                                                 world_size=self.gpu_world_size)

    def save(self, path: str, infos: dict | None = None) -> None:
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["env_state"] = self.env.state_dict()
        saved["infos"] = {**(infos or {}), "kleiyn": self.meta}
        tmp = f"{path}.tmp"
        torch.save(saved, tmp)
        os.replace(tmp, path)  # a crash mid-write never leaves a truncated checkpoint behind
        self.logger.save_model(path, self.current_learning_iteration)

    def load_checkpoint(self, path: Path) -> int:
        """Actor, critic, normalisers, optimiser and iteration count; training resumes at the next iteration."""
        data = read_checkpoint(path)
        check_compatible(data, self.env, path)
        actions = checkpoint_num_actions(data["actor_state_dict"])
        if actions != self.env.num_actions:
            if actions < self.env.num_actions or self.env.index.waist:
                raise UserError(f"checkpoint {path} acts on {actions} joints, this robot has {self.env.num_actions}")
            data = drop_locked_actions(data, self.env.index.spec_joint_dof)
            print(f"note: {path} was trained with the waist; its waist action is dropped for the locked waist",
                  flush=True)
        self.alg.load(data, None, True)
        if "env_state" in data and not self.env.load_state_dict(data["env_state"]):
            print(f"note: {path} was trained with another world count; curriculum levels start afresh", flush=True)
        self.current_learning_iteration = int(data.get("iter", 0)) + 1
        return self.current_learning_iteration

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        # The first iteration's cap (fresh or resumed); the logger sets each next one (_wrap_logger).
        cap_action_std(self.alg.get_policy(), self.std_cap_schedule, self.current_learning_iteration)
        super().learn(num_learning_iterations, init_at_random_ep_len)

    def _wrap_logger(self):
        logger = self.logger
        original = logger.log
        runner = self

        def log(**kw):
            drop_empty_episode_means(logger.ep_extras)
            summary = runner._summary(kw)
            if runner.verbose:
                original(**kw)
            else:
                with contextlib.redirect_stdout(io.StringIO()):
                    original(**kw)
            if logger.writer is not None:
                print(summary, flush=True)
            # After this iteration's update: the next rollout and update run under the next iteration's cap.
            cap_action_std(runner.alg.get_policy(), runner.std_cap_schedule, kw["it"] + 1)
            past_deadline, stop = runner._stop_flags()
            if stop:
                raise Terminated
            if past_deadline:
                raise TimeLimitReached

        logger.log = log
        self._t0 = time.time()

    def _stop_flags(self) -> tuple[bool, bool]:
        """(past the deadline, stop requested). Under torchrun every rank must stop at the same iteration (or the next
        gradient all-reduce hangs): the ranks agree on the latest clock and on any rank's request."""
        flags = [self.deadline is not None and time.time() > self.deadline, self.stop_requested]
        if self.is_distributed:
            shared = torch.tensor([float(f) for f in flags], device=self.device)
            torch.distributed.all_reduce(shared, op=torch.distributed.ReduceOp.MAX)
            flags = [bool(f > 0) for f in shared.tolist()]
        return flags[0], flags[1]

    def _summary(self, kw: dict) -> str:
        """Before rsl-rl clears its per-iteration buffers: iteration, throughput, reward and the task's metrics."""
        lg = self.logger
        it, total = kw["it"], kw["total_it"]
        steps = self.cfg["num_steps_per_env"] * self.env.num_envs * lg.gpu_world_size
        fps = steps / max(kw["collect_time"] + kw["learn_time"], 1e-9)
        std = kw["action_std"].detach().mean().item()
        parts = [f"it {it + 1:>5}/{total}", f"{fps:>9,.0f} steps/s", f"std {std:.3f}"]
        if len(lg.rewbuffer) > 0:
            parts.append(f"reward {statistics.mean(lg.rewbuffer):8.2f}")
            parts.append(f"ep {statistics.mean(lg.lenbuffer) * self.env.step_dt:5.1f} s")
        wanted = {"Episode/success": "success {:.2f}", "Curriculum/level": "level {:.2f}",
                  "Episode/climb_speed": "climb {:.2f} m/s", "Episode/max_height": "height {:.2f} m",
                  "Episode/distance": "dist {:.2f} m"}
        if self.env.cfg.task == "walk":
            wanted.pop("Episode/climb_speed")
            wanted.pop("Episode/max_height")
            wanted["Curriculum/level_stairs_up"] = "stairs up {:.2f}"
        else:
            wanted.pop("Episode/distance")
        for key, fmt in wanted.items():
            vals = [float(e[key]) for e in lg.ep_extras if key in e]
            if vals:
                parts.append(fmt.format(sum(vals) / len(vals)))
        done = it + 1 - kw["start_it"]
        elapsed = time.time() - self._t0
        eta = elapsed / max(done, 1) * (total - it - 1)
        parts.append(f"ETA {time.strftime('%H:%M:%S', time.gmtime(eta))}")
        return " | ".join(parts)
