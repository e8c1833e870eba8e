"""Throughput benchmark: ``python -m kleiyn_newton.bench --worlds 1024 4096``.

Scenario ``stand``: raw physics of KLEIYN PD-held in its standing pose on flat ground, one control step
(``substeps`` solver steps) captured as a graph, timed with device synchronisation. Reports env-steps/s
(control steps times worlds per second): the median over repeats and the spread (min..max).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp


def device_name(device: wp.context.Device) -> str:
    if device.is_cuda:
        return device.name  # e.g. "NVIDIA H100 80GB HBM3"
    return f"CPU ({platform.processor() or platform.machine()})"


def time_steps(step, device, steps: int, repeats: int, warmup: int) -> list[float]:
    """Seconds per call of ``step`` over ``steps`` calls, once per repeat, after ``warmup`` calls."""
    for _ in range(warmup):
        step()
    wp.synchronize_device(device)
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        wp.synchronize_device(device)
        out.append((time.perf_counter() - t0) / steps)
    return out


def parse_overrides(items: list[str], cls) -> dict:
    """``key=value`` strings to typed keyword arguments of dataclass ``cls`` (values cast to the field's type)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"bad override {item!r}: expected key=value with key in {sorted(fields)}")
        kind = str(fields[key].type)  # e.g. "bool | None" (annotations are strings here)
        if value.lower() == "none":
            out[key] = None
        elif "bool" in kind:
            if value.lower() not in ("true", "false", "1", "0"):
                raise ValueError(f"bad override {item!r}: {key} takes true or false")
            out[key] = value.lower() in ("true", "1")
        else:
            cast = next(t for name, t in (("int", int), ("float", float), ("str", str)) if name in kind)
            out[key] = cast(value)
    return out


def terrain_path(name: str) -> Path | None:
    """A committed terrain by name, ``flat`` (no terrain), or a USD path."""
    from kleiyn_newton import paths  # noqa: PLC0415

    if name == "flat":
        return None
    if name == "climb_grid_merged":  # the whole grid as one mesh (fewer broad-phase pairs than 100 meshes)
        import trimesh  # noqa: PLC0415

        from kleiyn_newton import terrain  # noqa: PLC0415
        from kleiyn_newton.assets.terrain import write_terrain_usd  # noqa: PLC0415

        grid = terrain.chimney_grid()
        grid.meshes = [("all", trimesh.util.concatenate([m for _, m in grid.meshes]))]
        return write_terrain_usd(grid, Path("/tmp/kleiyn_climb_grid_merged.usdc"))
    return paths.TERRAINS.get(name, Path(name))


def bench_stand(num_worlds: int, device: str | None, steps: int, repeats: int, warmup: int, sim=None,
                terrain: str = "flat") -> dict:
    """Every world standing in its default pose; on a terrain, world i starts at cell i mod cells."""
    from kleiyn_newton.assets.terrain import read_cell_table  # noqa: PLC0415
    from kleiyn_newton.world import World  # noqa: PLC0415

    t0 = time.perf_counter()
    boxes = box_terrain(terrain)
    if boxes is not None:
        world = _climb_boxes_world(num_worlds, device, sim, *boxes)
    else:
        path = terrain_path(terrain)
        origins = None
        if path is not None:
            table = read_cell_table(path)
            origins = table.origins[np.arange(num_worlds) % table.num_cells]
        world = World(num_worlds, device, sim=sim, terrain=path, origins=origins)
    world.capture()
    build_s = time.perf_counter() - t0
    per_step = time_steps(world.step, world.device, steps, repeats, warmup)
    rates = sorted(num_worlds / s for s in per_step)
    return {
        "scenario": "stand",
        "terrain": terrain,
        "mujoco_contacts": world.sim.use_mujoco_contacts,
        "worlds": num_worlds,
        "substeps": world.sim.substeps,
        "graph": world.graph is not None,
        "env_steps_per_s": statistics.median(rates),
        "env_steps_per_s_min": rates[0],
        "env_steps_per_s_max": rates[-1],
        "build_and_capture_s": build_s,
        "contacts_per_world": contacts_per_world(world),
        "triangle_pairs_per_world": triangle_pairs_per_world(world),
        "constraint_rows_per_world": constraint_rows_per_world(world),
        **solver_iterations(world),
        "device": device_name(world.device),
    }


def box_terrain(name: str) -> tuple[int, float] | None:
    """Slabs per arc and wall tile size [m] of the stand scenario's box terrain: ``climb_boxes`` (the defaults:
    BOX_ARC_SEGMENTS slabs, untiled faces), ``climb_boxes:N`` or ``climb_boxes:N:TILE``; None for any other
    terrain. ValueError for an N that is not a whole number >= 1 or a TILE that is not a size >= 0."""
    from kleiyn_newton.terrain import BOX_ARC_SEGMENTS  # noqa: PLC0415

    head, *rest = name.split(":")
    if head != "climb_boxes":
        return None
    usage = (f"--terrain {name}: climb_boxes[:N[:TILE]] needs a whole number N >= 1 of slabs per arc and a tile "
             "size >= 0 m")
    if len(rest) > 2 or (rest and not (rest[0].isdigit() and int(rest[0]) >= 1)):
        raise ValueError(usage)
    try:
        tile = float(rest[1]) if len(rest) == 2 else 0.0
    except ValueError:
        raise ValueError(usage) from None
    if not tile >= 0:
        raise ValueError(usage)
    return (int(rest[0]) if rest else BOX_ARC_SEGMENTS), tile


def _climb_boxes_world(num_worlds: int, device, sim, arc_segments: int, tile: float):
    """The CGCL grid's level-0 cells (smooth, r = 0.3 m; the columns in turn) as per-world boxes for MuJoCo's own
    collision, each world holding only its own cell, the wall faces in tiles of ``tile`` m (0: one box each); every
    robot in its cell's spawn pose (as the env starts)."""
    from kleiyn_newton import paths  # noqa: PLC0415
    from kleiyn_newton.assets.terrain import read_cell_table  # noqa: PLC0415
    from kleiyn_newton.env import cell_box_table  # noqa: PLC0415
    from kleiyn_newton.world import World  # noqa: PLC0415

    t = read_cell_table(paths.TERRAINS["climb_grid"])
    cells = t.cell(0, 0) + np.arange(num_worlds) % t.num_columns  # level-major: level 0 is the first row
    return World(num_worlds, device, sim=sim, cell_boxes=cell_box_table(t, tile, arc_segments)[cells],
                 **t.spawn(cells))


def contacts_per_world(world) -> float:
    """Contacts at the last step, per world: Newton's pipeline's count, or MuJoCo's own (its solver's cost grows
    with them, which is what separates a robot between walls from one on a plane)."""
    if world.collision_pipeline is not None:
        count = world.contacts.rigid_contact_count.numpy()[0]
    else:
        count = world.solver.mjw_data.nacon.numpy()[0]
    return float(count) / world.num_worlds


def constraint_rows_per_world(world) -> float:
    """MuJoCo's constraint rows (active contacts' friction-cone rows, joint limits) per world at the last step: what
    its solver's cost grows with. Contacts found but not active (within the detection gap only) add none."""
    return float(world.solver.mjw_data.nefc.numpy().mean())


def solver_iterations(world) -> dict:
    """MuJoCo-Warp's solver iterations at the last substep, mean and max over the worlds: a batched solve runs until
    its slowest world converges (or the cap, SimConfig.iterations)."""
    it = world.solver.mjw_data.solver_niter.numpy()
    return {"solver_iterations_mean": float(it.mean()), "solver_iterations_max": int(it.max())}


def triangle_pairs_per_world(world) -> float | None:
    """Terrain triangles near a robot shape at the last step, per world (Newton's pipeline with meshes; else None):
    each one is a triangle-vs-shape contact query of the narrow phase, the step's largest cost on the mesh grid."""
    pipeline = world.collision_pipeline
    count = None if pipeline is None else getattr(pipeline.narrow_phase, "triangle_pairs_count", None)
    return None if count is None else float(count.numpy()[0]) / world.num_worlds


def device_memory_used(device) -> int | None:
    """Bytes of live allocations on a CUDA device (Warp's and torch's), None on the CPU. Not the card's free memory:
    both libraries keep freed blocks in their pools, so an environment built after another one was dropped would
    reuse them and seem to take less than nothing (seen on the H100: -0.56 MiB per world)."""
    if not device.is_cuda:
        return None
    import torch  # noqa: PLC0415

    gc.collect()  # a dropped environment's arrays go back to the pools now, not at some later collection
    wp.synchronize_device(device)
    if wp.is_mempool_enabled(device):
        return torch.cuda.memory_allocated(device.ordinal) + int(wp.get_mempool_used_mem_current(device))
    return int(device.total_memory - device.free_memory)  # no Warp pool: its frees reach the card at once


def bench_env(task: str, num_worlds: int, device: str | None, steps: int, repeats: int, warmup: int,
              sim: dict | None = None, profile_steps: int = 0, env_overrides: dict | None = None) -> dict:
    """The full environment step (physics + every task kernel + the torch side) with random actions, next to the
    physics part of that step alone in the same worlds (the task kernels' overhead), and next to raw physics of the
    same scene: a separate world at the same cells, MuJoCo's PD holding every robot in its default pose."""
    import torch  # noqa: PLC0415

    from kleiyn_newton.env import cell_box_table, resolve_terrain  # noqa: PLC0415
    from kleiyn_newton.world import World, resolve_device  # noqa: PLC0415

    dev = resolve_device(device)
    mem0 = device_memory_used(dev)
    t0 = time.perf_counter()
    env = _task_env(task, num_worlds, dev, sim, env_overrides)
    cfg = env.cfg
    build_s = time.perf_counter() - t0
    mem1 = device_memory_used(dev)
    actions = torch.zeros(num_worlds, env.num_actions, device=env.device)
    # Seeded: the same random actions in every run, whatever drew from torch's global generator before.
    rng = torch.Generator(device=env.device).manual_seed(cfg.seed)

    def env_step():
        actions.normal_(generator=rng)
        env.step(actions)

    per_env = time_steps(env_step, dev, steps, repeats, warmup)
    # The physics part of the same step in the same worlds (PD law, wrench, collision, solver substeps; none of the
    # task's kernels), from the states random actions led to: what the task kernels add is the rest.
    physics = _physics_only(env)
    per_physics = time_steps(physics, dev, steps, repeats, warmup)
    cells = env.buf.cell.numpy()
    t = env.table
    boxes = None
    if cfg.terrain_boxes:
        boxes = cell_box_table(t, cfg.terrain_box_tile, cfg.terrain_box_arc_segments)[cells]
    raw = World(num_worlds, str(dev), waist=cfg.waist, sim=env.world.sim,
                terrain=None if cfg.terrain_boxes else resolve_terrain(cfg), cell_boxes=boxes, **t.spawn(cells))
    raw.capture()
    per_raw = time_steps(raw.step, dev, steps, repeats, warmup)
    profile = None
    if profile_steps:  # eager env steps (graph off), kernel by kernel
        graph, env.world.graph = env.world.graph, None
        profile = profile_kernels(env_step, dev, profile_steps)
        env.world.graph = graph
    env_rate, raw_rate = statistics.median(num_worlds / s for s in per_env), statistics.median(num_worlds / s for s in per_raw)
    physics_rate = statistics.median(num_worlds / s for s in per_physics)
    return {
        "scenario": "env",
        "task": task,
        "worlds": num_worlds,
        "terrain": cfg.terrain + (" (per-world boxes)" if cfg.terrain_boxes else ""),
        "mujoco_contacts": env.world.sim.use_mujoco_contacts,
        "env_steps_per_s": env_rate,
        "env_steps_per_s_min": min(num_worlds / s for s in per_env),
        "env_steps_per_s_max": max(num_worlds / s for s in per_env),
        "raw_physics_steps_per_s": raw_rate,  # a separate world, every robot standing (no actions)
        "env_physics_steps_per_s": physics_rate,  # the env's own worlds and control law, task kernels left out
        "kernel_overhead": 1.0 - env_rate / physics_rate,  # share of the env step spent in the task's kernels
        "overhead_vs_standing": 1.0 - env_rate / raw_rate,  # also counts the physics of moving, falling robots
        "env_memory_bytes_per_world": None if mem0 is None else (mem1 - mem0) / num_worlds,
        "contacts_per_world": contacts_per_world(env.world),  # after the timed steps of random actions
        "triangle_pairs_per_world": triangle_pairs_per_world(env.world),
        "constraint_rows_per_world": constraint_rows_per_world(env.world),
        **solver_iterations(env.world),
        "build_and_capture_s": build_s,
        "graph": env.world.graph is not None,
        "device": device_name(dev),
        "profile_ms_per_step": None if profile is None else [{"kernel": k, "ms": v} for k, v in profile[:25]],
    }


def profile_kernels(step, device, steps: int) -> list[tuple[str, float]]:
    """Milliseconds per call of ``step`` spent in each Warp kernel, largest first. ``step`` must launch eagerly (no
    graph replay, whose kernels are invisible). CUDA: Warp's activity timing; CPU: each launch timed on the host
    (CPU launches run to completion)."""
    totals: dict[str, float] = {}
    if device.is_cuda:
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
        for _ in range(steps):
            step()
        for r in wp.timing_end():
            totals[r.name] = totals.get(r.name, 0.0) + r.elapsed
    else:
        launch = wp.launch

        def timed(kernel, *args, **kwargs):
            t0 = time.perf_counter()
            out = launch(kernel, *args, **kwargs)
            name = getattr(kernel, "key", str(kernel))
            totals[name] = totals.get(name, 0.0) + 1e3 * (time.perf_counter() - t0)
            return out

        wp.launch = timed
        try:
            for _ in range(steps):
                step()
        finally:
            wp.launch = launch
    return sorted(((k, v / steps) for k, v in totals.items()), key=lambda kv: -kv[1])


def _physics_only(env):
    """One control period of the env's physics alone, replayed as a graph where the env uses one."""
    w = env.world
    if w.graph is None:
        return lambda: w.simulate(env._substep)
    with wp.ScopedDevice(w.device), wp.ScopedCapture() as capture:
        w.simulate(env._substep)
    return lambda: wp.capture_launch(capture.graph)


def _task_env(task: str, num_worlds: int, dev, sim: dict | None, env_overrides: dict | None = None):
    """A task's environment with its default config, ``sim`` and top-level EnvConfig overrides on top."""
    from kleiyn_newton.env import KleiynEnv  # noqa: PLC0415
    from kleiyn_newton.tasks import make_config  # noqa: PLC0415

    cfg = dataclasses.replace(make_config(task, num_envs=num_worlds), **(env_overrides or {}))
    cfg.sim = dataclasses.replace(cfg.sim, **(sim or {}))
    return KleiynEnv(cfg, str(dev))


def time_ppo(alg, env, obs, steps_per_env: int, iterations: int, warmup: int, device) -> tuple[list[float], list[float]]:
    """Seconds of rollout collection and of the update for each timed PPO iteration of an rsl-rl algorithm on a
    VecEnv (the runner's loop without its logging), with device synchronisation; also used for mjlab's task."""
    import torch  # noqa: PLC0415

    alg.train_mode()
    collect, learn = [], []
    for it in range(warmup + iterations):
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        with torch.inference_mode():
            for _ in range(steps_per_env):
                obs, rewards, dones, extras = env.step(alg.act(obs))
                alg.process_env_step(obs, rewards, dones, extras)
            alg.compute_returns(obs)
        wp.synchronize_device(device)
        t1 = time.perf_counter()
        alg.update()
        wp.synchronize_device(device)
        if it >= warmup:
            collect.append(t1 - t0)
            learn.append(time.perf_counter() - t1)
    return collect, learn


def train_row(task: str, num_worlds: int, steps_per_env: int, collect: list[float], learn: list[float],
              device: str) -> dict:
    samples = steps_per_env * num_worlds
    rates = [samples / (c + u) for c, u in zip(collect, learn)]
    c, u = statistics.median(collect), statistics.median(learn)
    return {
        "scenario": "train",
        "task": task,
        "worlds": num_worlds,
        "samples_per_iteration": samples,
        "samples_per_s": statistics.median(rates),
        "samples_per_s_min": min(rates),
        "samples_per_s_max": max(rates),
        "collection_s": c,
        "update_s": u,
        "collection_share": c / (c + u),
        "device": device,
    }


def bench_train(task: str, num_worlds: int, device: str | None, iterations: int, warmup: int,
                sim: dict | None = None, env_overrides: dict | None = None) -> dict:
    """train.py's PPO iteration (rsl-rl runner, default config): rollout collection and the update, timed
    separately with device synchronisation, as samples (control steps x worlds) per second."""
    from kleiyn_newton.training import Runner, default_train_cfg  # noqa: PLC0415
    from kleiyn_newton.world import resolve_device  # noqa: PLC0415

    dev = resolve_device(device)
    env = _task_env(task, num_worlds, dev, sim, env_overrides)
    cfg = default_train_cfg(task)
    runner = Runner(env, cfg, None, env.device, meta={})
    steps = cfg["num_steps_per_env"]
    collect, learn = time_ppo(runner.alg, env, env.get_observations(), steps, iterations, warmup, dev)
    return train_row(task, num_worlds, steps, collect, learn, device_name(dev))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m kleiyn_newton.bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", type=int, nargs="+", default=[1024, 4096, 8192, 16384],
                   help="world counts (default: 1024 4096 8192 16384)")
    p.add_argument("--device", default=None, help="Warp device (default: cuda:0 if present, else cpu)")
    p.add_argument("--steps", type=int, default=200, help="timed control steps per repeat (default: 200)")
    p.add_argument("--repeats", type=int, default=5, help="repeats; the median is reported (default: 5)")
    p.add_argument("--warmup", type=int, default=20, help="untimed control steps first (default: 20)")
    p.add_argument("--sim", nargs="*", default=[], metavar="KEY=VALUE",
                   help="SimConfig overrides, e.g. --sim cone=pyramidal impratio=1 iterations=10")
    p.add_argument("--env", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env and train scenarios: top-level EnvConfig overrides, e.g. --env terrain_boxes=true")
    p.add_argument("--scenario", choices=["stand", "env", "train"], default="stand",
                   help="stand: raw physics of the standing robot; env: the full environment step with random "
                        "actions next to raw physics of the same scene; train: PPO iterations of train.py, "
                        "collection and update (default: stand)")
    p.add_argument("--iterations", type=int, default=5, help="train scenario: timed PPO iterations (default: 5)")
    p.add_argument("--task", nargs="+", default=["climb", "walk"], help="env scenario: tasks (default: climb walk)")
    p.add_argument("--terrain", nargs="+", default=["flat"],
                   help="stand scenario: flat, climb_grid, climb_eval, walk_grid, climb_grid_merged, climb_boxes "
                        "(the grid's level-0 cells as per-world boxes, MuJoCo's collision; climb_boxes:N with N "
                        "slabs per arc, climb_boxes:N:TILE with the wall faces in tiles of TILE m) or a terrain USD "
                        "path")
    p.add_argument("--profile", type=int, default=0, metavar="STEPS",
                   help="env scenario: also time every kernel over STEPS eager steps and print the top ones")
    p.add_argument("--mjlab", default=None, metavar="PREFIX",
                   help="env and train scenarios: also time mjlab's Go1 flat velocity task at the same world counts, "
                        "in a subprocess whose PYTHONPATH starts with this install prefix of mjlab and its pins")
    p.add_argument("--mjlab-deps", default=None, metavar="SITE",
                   help="a site directory whose packages the mjlab subprocess may use too, less its mujoco, "
                        "mujoco-warp, newton and rsl-rl (e.g. the main install prefix on the GPU machine)")
    p.add_argument("--json", type=Path, default=None, help="also write the results to this JSON file")
    args = p.parse_args(argv)
    from kleiyn_newton.cli import init_warp  # noqa: PLC0415

    init_warp()
    if min(args.worlds) < 1 or args.steps < 1 or args.repeats < 1:
        p.error("--worlds, --steps and --repeats must be positive")
    from kleiyn_newton.tasks.config import EnvConfig  # noqa: PLC0415
    from kleiyn_newton.world import SimConfig  # noqa: PLC0415

    try:
        sim_overrides = parse_overrides(args.sim, SimConfig)  # applied on top of each scenario's own settings
        sim = SimConfig(**sim_overrides)
        env_overrides = parse_overrides(args.env, EnvConfig)
        for terrain in args.terrain:
            box_terrain(terrain)
    except ValueError as exc:
        p.error(str(exc))
    results = []
    if args.scenario == "train":
        print(f"{'task':6s} {'worlds':>7s} {'samples/s':>12s} {'collect s':>10s} {'update s':>9s} {'collect %':>9s}"
              "  device", flush=True)
        for task in args.task:
            for n in args.worlds:
                r = bench_train(task, n, args.device, args.iterations, max(1, args.warmup // 10), sim_overrides,
                                env_overrides)
                results.append(r)
                _save(results, args.json)
                print(f"{task:6s} {n:7d} {r['samples_per_s']:12,.0f} {r['collection_s']:10.3f} {r['update_s']:9.3f} "
                      f"{100 * r['collection_share']:8.1f}%  {r['device']}", flush=True)
        results += run_mjlab(args, results, train=True)
        return _write(results, args.json)
    if args.scenario == "env":
        print(f"{'task':6s} {'worlds':>7s} {'env-steps/s':>12s} {'its physics':>12s} {'kernels':>8s} "
              f"{'standing':>12s} {'vs stand':>8s} {'MiB/world':>9s}  device", flush=True)
        for task in args.task:
            for n in args.worlds:
                r = bench_env(task, n, args.device, args.steps, args.repeats, args.warmup, sim_overrides,
                              args.profile, env_overrides)
                results.append(r)
                _save(results, args.json)
                mem = r["env_memory_bytes_per_world"]
                mem = f"{mem / 2**20:9.3f}" if mem is not None else f"{'-':>9s}"
                print(f"{task:6s} {n:7d} {r['env_steps_per_s']:12,.0f} {r['env_physics_steps_per_s']:12,.0f} "
                      f"{100 * r['kernel_overhead']:7.1f}% {r['raw_physics_steps_per_s']:12,.0f} "
                      f"{100 * r['overhead_vs_standing']:7.1f}% {mem}  {r['device']}", flush=True)
                for row in (r["profile_ms_per_step"] or [])[:12]:
                    print(f"    {row['ms']:8.3f} ms/step  {row['kernel']}", flush=True)
        results += run_mjlab(args, results, train=False)
        return _write(results, args.json)
    print(f"{'scenario':10s} {'terrain':18s} {'contacts':8s} {'worlds':>7s} {'env-steps/s':>12s} {'spread':>21s} "
          f"{'contacts/world':>14s}  device", flush=True)
    for terrain in args.terrain:
        for n in args.worlds:
            r = bench_stand(n, args.device, args.steps, args.repeats, args.warmup, sim, terrain)
            r["sim"] = dataclasses.asdict(sim)
            results.append(r)
            _save(results, args.json)
            spread = f"{r['env_steps_per_s_min']:,.0f}..{r['env_steps_per_s_max']:,.0f}"
            contacts = "mujoco" if r["mujoco_contacts"] else "newton"
            print(f"{r['scenario']:10s} {terrain:18s} {contacts:8s} {n:7d} {r['env_steps_per_s']:12,.0f} {spread:>21s}"
                  f" {r['contacts_per_world']:14.1f}  {r['device']}", flush=True)
    return _write(results, args.json)


# Packages of the main install that the mjlab subprocess must not see: mjlab pins other versions of them.
_MJLAB_SHADOWED = ("mujoco", "mujoco_warp", "newton", "rsl_rl", "rsl_rl_lib")


def mjlab_pythonpath(prefix, deps_site, tmp: Path) -> list[str]:
    """The PYTHONPATH of an mjlab subprocess: mjlab's prefix, then links (made under ``tmp``) to every package of
    ``deps_site`` except the ones mjlab pins differently, then this repository."""
    path = [str(Path(prefix).resolve())]
    if deps_site:
        deps = tmp / "deps"
        deps.mkdir()
        for entry in Path(deps_site).iterdir():
            stem = entry.name.split("-")[0].split(".")[0]
            if stem.lower() not in _MJLAB_SHADOWED:
                (deps / entry.name).symlink_to(entry.resolve())
        path.append(str(deps))
    return [*path, str(Path(__file__).resolve().parents[1])]


def run_mjlab(args, ours: list[dict], train: bool) -> list[dict]:
    """mjlab's Go1 flat task at the same world counts, in a subprocess (kleiyn_newton/bench_mjlab.py); its rows,
    or one row saying why it could not run."""
    if not args.mjlab:
        return []
    import subprocess  # noqa: PLC0415
    import tempfile  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        path = mjlab_pythonpath(args.mjlab, args.mjlab_deps, Path(tmp))
        out = Path(tmp) / "mjlab.json"
        cmd = [sys.executable, "-m", "kleiyn_newton.bench_mjlab", "--worlds", *map(str, args.worlds), "--steps",
               str(args.steps), "--repeats", str(args.repeats), "--warmup", str(args.warmup), "--json", str(out)]
        if train:
            cmd += ["--iterations", str(args.iterations)]
        if args.device:
            cmd += ["--device", args.device]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(path), "MUJOCO_GL": "disable"}
        proc = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True)
        for line in proc.stdout.splitlines():  # its result lines, not mjlab's manager tables
            if line.startswith("mjlab "):
                print(line, flush=True)
        if proc.returncode != 0 or not out.is_file():
            why = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            print(f"mjlab could not run: {why}", flush=True)
            return [{"scenario": "mjlab", "error": why}]
        rows = json.loads(out.read_text())
    if not train:
        walk = {r["worlds"]: r["env_steps_per_s"] for r in ours if r.get("task") == "walk"}
        for r in rows:
            if r["scenario"] == "env" and r["worlds"] in walk:
                r["walk_over_mjlab"] = walk[r["worlds"]] / r["env_steps_per_s"]
                print(f"walk env step over mjlab Go1 at {r['worlds']} worlds: {r['walk_over_mjlab']:.2f}x",
                      flush=True)
    return [{**r, "scenario": f"mjlab_{r['scenario']}"} for r in rows]


def _save(results: list[dict], path: Path | None) -> None:
    """Write the rows so far: on a machine that may be taken back (or a command cut off) the finished rows survive."""
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2))


def _write(results: list[dict], path: Path | None) -> int:
    _save(results, path)
    if path:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
