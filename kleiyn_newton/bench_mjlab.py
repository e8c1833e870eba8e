"""mjlab's Go1 flat velocity task (``Mjlab-Velocity-Flat-Unitree-Go1``) timed the way ``kleiyn_newton.bench``
times ours: the full env step with random actions, and PPO iterations (collection and update). Runs in a
subprocess whose PYTHONPATH starts with mjlab's own install prefix (mjlab pins other mujoco, mujoco-warp and
rsl-rl versions than newton), so it imports nothing of newton; ``bench.py --mjlab PREFIX`` starts it.

mjlab imports viser, mjviser, wandb, mediapy and imageio_ffmpeg at import time though an env step uses none of
them; stand-in modules are served for those names (``--real-viewers`` turns that off).

    PYTHONPATH=PREFIX python -m kleiyn_newton.bench_mjlab --worlds 1024 4096 --json out.json
"""

from __future__ import annotations

import abc
import argparse
import contextlib
import dataclasses
import importlib.abc
import importlib.machinery
import io
import json
import os
import statistics
import sys
import time
import types

TASK = "Mjlab-Velocity-Flat-Unitree-Go1"
STAND_INS = ("viser", "mjviser", "wandb", "mediapy", "imageio_ffmpeg")


class _Anything(abc.ABCMeta):
    """A class whose every attribute and call is another stand-in: enough for import-time use. An ABCMeta so that
    mjlab's classes may derive from a stand-in and an abstract base at once."""

    def __getattr__(cls, name):
        if name.startswith("__") and name.endswith("__"):
            raise AttributeError(name)
        value = _Anything(name, (), {})
        setattr(cls, name, value)  # the same stand-in every time (isinstance, issubclass)
        return value

    def __call__(cls, *args, **kwargs):
        return cls

    def __iter__(cls):
        return iter(())

    def __bool__(cls):
        return False


class _StandInModule(types.ModuleType):
    def __getattr__(self, name):
        if name.startswith("__") and name.endswith("__"):
            raise AttributeError(name)
        value = _Anything(name, (), {})
        setattr(self, name, value)
        return value


class _StandInFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path, target=None):
        if fullname.split(".")[0] in STAND_INS:
            return importlib.machinery.ModuleSpec(fullname, self, is_package=True)
        return None

    def create_module(self, spec):
        module = _StandInModule(spec.name)
        module.__path__ = []
        return module

    def exec_module(self, module):
        pass


def make_env(num_worlds: int, device: str):
    import mjlab.tasks  # noqa: F401, PLC0415  (registers the tasks)
    import warp as wp  # noqa: PLC0415

    wp.config.log_level = wp.LOG_WARNING  # no line per loaded kernel module
    from mjlab.envs import ManagerBasedRlEnv  # noqa: PLC0415
    from mjlab.rl import RslRlVecEnvWrapper  # noqa: PLC0415
    from mjlab.tasks.registry import load_env_cfg, load_rl_cfg  # noqa: PLC0415

    env_cfg, rl_cfg = load_env_cfg(TASK), load_rl_cfg(TASK)
    env_cfg.scene.num_envs = num_worlds
    env = RslRlVecEnvWrapper(ManagerBasedRlEnv(cfg=env_cfg, device=device), clip_actions=rl_cfg.clip_actions)
    return env, rl_cfg, env_cfg


def bench_env(num_worlds: int, device: str, steps: int, repeats: int, warmup: int) -> dict:
    import torch  # noqa: PLC0415
    import warp as wp  # noqa: PLC0415

    from kleiyn_newton.bench import device_name, time_steps  # noqa: PLC0415

    t0 = time.perf_counter()
    env, _, env_cfg = make_env(num_worlds, device)
    build_s = time.perf_counter() - t0
    actions = torch.zeros(num_worlds, env.num_actions, device=device)
    rates = [num_worlds / s for s in time_steps(lambda: env.step(actions.normal_()), device, steps, repeats, warmup)]
    env.close()
    return {"scenario": "env", "task": TASK, "worlds": num_worlds, "env_steps_per_s": statistics.median(rates),
            "env_steps_per_s_min": min(rates), "env_steps_per_s_max": max(rates), "build_s": build_s,
            "decimation": getattr(env_cfg, "decimation", None), "device": device_name(wp.get_device(device))}


def bench_train(num_worlds: int, device: str, iterations: int, warmup: int) -> dict:
    import warp as wp  # noqa: PLC0415
    from mjlab.rl import MjlabOnPolicyRunner  # noqa: PLC0415

    from kleiyn_newton.bench import device_name, time_ppo, train_row  # noqa: PLC0415

    env, rl_cfg, _ = make_env(num_worlds, device)
    cfg = dataclasses.asdict(rl_cfg)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints both models
        runner = MjlabOnPolicyRunner(env, cfg, None, device)
    steps = cfg["num_steps_per_env"]
    obs = env.get_observations().to(device)
    collect, learn = time_ppo(runner.alg, env, obs, steps, iterations, warmup, device)
    env.close()
    return train_row(TASK, num_worlds, steps, collect, learn, device_name(wp.get_device(device)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m kleiyn_newton.bench_mjlab", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", type=int, nargs="+", default=[1024, 4096])
    p.add_argument("--device", default=None, help="cuda:0 if present, else cpu")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--iterations", type=int, default=0, help="also time this many PPO iterations (default: none)")
    p.add_argument("--real-viewers", action="store_true", help="import the real viser/wandb/... (must be installed)")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "disable")
    os.environ.setdefault("MJLAB_WARP_QUIET", "1")
    if not args.real_viewers:
        sys.meta_path.insert(0, _StandInFinder())
    import torch  # noqa: PLC0415

    device = args.device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    results = []
    for n in args.worlds:
        r = bench_env(n, device, args.steps, args.repeats, args.warmup)
        results.append(r)
        print(f"mjlab env    {n:7d} {r['env_steps_per_s']:12,.0f} env-steps/s  {r['device']}", flush=True)
        if args.iterations:
            r = bench_train(n, device, args.iterations, max(1, args.warmup // 10))
            results.append(r)
            print(f"mjlab train  {n:7d} {r['samples_per_s']:12,.0f} samples/s    {r['device']}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
