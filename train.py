#!/usr/bin/env python3
"""Train KLEIYN with PPO (rsl-rl) on Newton: ``python train.py --task climb`` (or ``walk``).

Runs write to LOGDIR/TASK/RUN_NAME: TensorBoard events, model_<iteration>.pt checkpoints (every --save-interval
iterations, at the end, on Ctrl-C and after the iteration in which SIGTERM came (exit status 143); written
atomically) and config.json (the resolved configuration). Any field of the environment or training configuration can
be overridden: --set env.curriculum.mode=schedule train.algorithm.learning_rate=3e-4 env.rewards.tracking_velocity=2.0
...

Multi-GPU: torchrun --nproc_per_node=K train.py --task climb (each rank its own GPU, worlds and seed; rsl-rl
synchronises gradients and normalisers; rank 0 logs and saves). With --device cpu the K processes synchronise over
gloo instead of NCCL (how the tests check that path).
"""

from __future__ import annotations

import argparse
import copy
import os
import signal
import sys
import time
from pathlib import Path

from kleiyn_newton.cli import ArgumentParser, UserError, heartbeat, init_warp, run_main

CPU_DEFAULT_ENVS = 16
GPU_DEFAULT_ENVS = 4096


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="train.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", choices=["climb", "walk"], default="climb", help="task to learn (default: climb)")
    p.add_argument("--num-envs", type=int, default=None,
                   help=f"parallel worlds (default: {GPU_DEFAULT_ENVS} on CUDA, {CPU_DEFAULT_ENVS} on the CPU)")
    p.add_argument("--device", default=None, help="cuda, cuda:N or cpu (default: cuda if available, else cpu)")
    p.add_argument("--max-iterations", type=int, default=None, help="PPO iterations to run (default: 1500)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: 0; +rank under torchrun)")
    p.add_argument("--no-waist", action="store_true",
                   help="the locked-waist robot (the paper's ablation); with --resume of a waist run, that policy "
                        "with its waist action dropped (the other joints act as before)")
    p.add_argument("--fixed-r", type=float, default=None, metavar="R",
                   help="CGCL ablation: train on chimneys whose junction radius stays R metres at every level "
                        "(the levels still raise the walls' roughness)")
    p.add_argument("--resume", default=None, metavar="PATH",
                   help="continue from a checkpoint or run directory (its latest checkpoint): iteration count, "
                        "optimiser and normalisers; writes on into that run directory unless --run-name is given")
    p.add_argument("--logdir", default="logs", help="root of the run directories (default: logs)")
    p.add_argument("--run-name", default=None, help="run directory name (default: date and time)")
    p.add_argument("--save-interval", type=int, default=None, help="iterations between checkpoints (default: 100)")
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                   help="override config fields: env.<field>... or train.<field>... (see config.json of a run)")
    p.add_argument("--time-limit", type=float, default=None, metavar="MINUTES",
                   help="stop after the iteration that passes this much wall-clock time since start, saving a "
                        "checkpoint to --resume from (training in chunks on time-limited machines)")
    p.add_argument("--verbose", action="store_true", help="print rsl-rl's full per-iteration block")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.num_envs is not None and args.num_envs < 1:
        raise UserError(f"--num-envs must be a positive number of worlds, got {args.num_envs}")
    if args.max_iterations is not None and args.max_iterations < 1:
        raise UserError(f"--max-iterations must be positive, got {args.max_iterations}")
    if args.time_limit is not None and args.time_limit <= 0:
        raise UserError(f"--time-limit must be a positive number of minutes, got {args.time_limit}")
    started = time.time()
    print("kleiyn-newton: loading Newton, Warp and rsl-rl ...", flush=True)  # heavy imports only now
    init_warp()
    import torch  # noqa: PLC0415

    from kleiyn_newton import training as tr  # noqa: PLC0415
    from kleiyn_newton.tasks import make_config  # noqa: PLC0415

    rank, world_size = int(os.environ.get("LOCAL_RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))
    device = args.device or ("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda":
        device = f"cuda:{rank}"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise UserError(f"--device {device}: no CUDA device is available")
    if world_size > 1 and device not in (f"cuda:{rank}", "cpu"):
        raise UserError(f"under torchrun every rank needs its own GPU, cuda:{rank} (rank {rank} got --device {device})")

    resume_ckpt = tr.find_checkpoint(args.resume) if args.resume else None
    if resume_ckpt is not None:
        env_cfg, train_cfg = tr.load_config(resume_ckpt.parent)
        if env_cfg.task != args.task and "--task" in (argv or sys.argv):
            raise UserError(f"--resume {resume_ckpt} is a {env_cfg.task!r} run, not {args.task!r}")
        saved = {"env": tr.env_config_to_dict(env_cfg), "train": copy.deepcopy(train_cfg)}
    else:
        env_cfg, train_cfg = make_config(args.task), tr.default_train_cfg(args.task)
    if args.num_envs is not None:
        env_cfg.num_envs = args.num_envs
    elif resume_ckpt is None:
        env_cfg.num_envs = GPU_DEFAULT_ENVS if device.startswith("cuda") else CPU_DEFAULT_ENVS
    if args.seed is not None:
        env_cfg.seed = args.seed
    if args.no_waist:
        if resume_ckpt is not None and env_cfg.waist and args.run_name is None:
            # Its checkpoints and config would go into the waist run's own directory.
            raise UserError(f"--resume {resume_ckpt} --no-waist makes a locked-waist run of a waist run: "
                            "give it its own --run-name")
        env_cfg.waist = False
    if args.fixed_r is not None:
        env_cfg.fixed_radius = args.fixed_r  # r frozen, the rest of the curriculum (roughness, promotion) as CGCL's
    if args.max_iterations is not None:
        train_cfg["max_iterations"] = args.max_iterations
    if args.save_interval is not None:
        train_cfg["save_interval"] = args.save_interval
    tr.apply_overrides(env_cfg, train_cfg, args.set)
    if resume_ckpt is not None and rank == 0:
        # A fork means to change some (a reward weight); a typo in a resumed arm's --set should not pass unseen.
        changed = tr.config_changes(saved, {"env": tr.env_config_to_dict(env_cfg), "train": train_cfg})
        for line in changed:
            print(f"note: {resume_ckpt.parent.name}'s saved config changes: {line}", flush=True)
    if train_cfg.get("std_cap_schedule") is not None:
        tr.check_std_cap_schedule(train_cfg["std_cap_schedule"])  # before minutes of building worlds
    iterations = int(train_cfg["max_iterations"])
    budget = train_cfg.get("iteration_budget")
    if budget is not None:
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise UserError(f"train.iteration_budget must be a positive number of iterations, got {budget!r}")
        done = int(tr.read_checkpoint(resume_ckpt).get("iter", -1)) + 1 if resume_ckpt is not None else 0
        if done >= budget:
            print(f"{resume_ckpt} has trained {done} iterations, its budget (train.iteration_budget={budget}): "
                  "nothing to train", flush=True)
            return 0
        iterations = min(iterations, budget - done)
    env_cfg.seed += rank  # each rank its own worlds

    if resume_ckpt is not None and args.run_name is None:
        run_dir = resume_ckpt.parent
    else:
        name = args.run_name or time.strftime("%Y-%m-%d_%H-%M-%S")
        run_dir = Path(args.logdir) / env_cfg.task / name
        if run_dir.exists() and any(run_dir.iterdir()) and resume_ckpt is None:
            raise UserError(f"run directory {run_dir} exists: pick another --run-name or --resume it")
    train_cfg["run_name"] = run_dir.name

    from kleiyn_newton.env import KleiynEnv  # noqa: PLC0415

    print(f"building {env_cfg.num_envs} {env_cfg.task} worlds on {device} (Warp compiles kernels on first use: "
          "the first run on a machine takes minutes) ...", flush=True)
    t0 = time.time()
    with heartbeat("building the environment"):
        env = KleiynEnv(env_cfg, device)
    print(f"environment ready in {time.time() - t0:.0f} s: {env.num_envs} worlds, {env.num_actions} actions, "
          f"observations {env.policy_layout['commands'].stop} (actor) + 58 (critic)", flush=True)
    meta = {"task": env_cfg.task, "env": tr.env_config_to_dict(env_cfg), "train": train_cfg}
    if rank == 0:
        run_dir.mkdir(parents=True, exist_ok=True)
        tr.save_config(run_dir, env_cfg, train_cfg, {"argv": sys.argv if argv is None else ["train.py", *argv],
                                                     "processes": world_size,
                                                     "devices": tr.device_names(device, world_size)})
    deadline = None if args.time_limit is None else started + 60.0 * args.time_limit
    runner = tr.Runner(env, train_cfg, str(run_dir) if rank == 0 else None, env.device, meta=meta,
                       verbose=args.verbose, deadline=deadline)
    if resume_ckpt is not None:
        start = runner.load_checkpoint(resume_ckpt)
        print(f"resumed {resume_ckpt}: continuing at iteration {start}", flush=True)
    print(f"training {iterations} iterations into {run_dir} (TensorBoard: tensorboard --logdir {run_dir})",
          flush=True)
    # SIGTERM (a job scheduler's or kill's stop; SIGINT is ignored in background jobs) ends the run after the
    # current iteration, with a checkpoint, instead of killing it between two saves.
    previous = signal.signal(signal.SIGTERM, lambda *_: setattr(runner, "stop_requested", True))
    try:
        # Random episode lengths on resume too: the rebuilt env starts every world at once, and worlds in step
        # would finish their episodes together (no episode statistics for 20 s, then only the falls).
        runner.learn(num_learning_iterations=iterations, init_at_random_ep_len=True)
    except (KeyboardInterrupt, tr.TimeLimitReached, tr.Terminated) as stop:
        why, code = {tr.TimeLimitReached: ("time limit reached", 0), tr.Terminated: ("terminated (SIGTERM)", 143)}.get(
            type(stop), ("interrupted", 130))
        if rank == 0:
            path = run_dir / f"model_{runner.current_learning_iteration}.pt"
            runner.save(str(path))
            runner.logger.stop_logging_writer()  # flush the TensorBoard events
            print(f"\n{why}: saved {path} (continue with --resume {run_dir})", flush=True)
        return code
    finally:
        signal.signal(signal.SIGTERM, previous)
        # A process group left to the interpreter's exit can abort a rank there ("terminate called without an
        # active exception" from gloo's threads, seen on CPU processes): close it while every thread is alive.
        if torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()
    if rank == 0:
        print(f"done: {run_dir / f'model_{runner.current_learning_iteration}.pt'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
