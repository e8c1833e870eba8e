"""Compile, on a machine without a GPU, the CUDA kernels that the GPU runs will load, into Warp's kernel cache.

A fresh GPU machine spends minutes of its lease compiling Newton's, MuJoCo-Warp's and the project's kernels on first
use. Warp's NVRTC compiles for a named architecture without a device (``wp.compile_aot_module(arch=...)``), and a
module's cache entry is keyed by its source hash, which does not depend on the device. So: run the workloads here on
the CPU at a tiny size (that creates every module and kernel overload the GPU runs will use), then compile each
loaded module for the GPU's architecture into the cache, and carry the cache over (scripts/warp_cache.sh). A module
that the GPU path creates differently (or only there) is simply compiled there as before. The modules launched with
an explicit block_dim (tile kernels: 1 on the CPU, tuned on a GPU) are compiled for GPU_BLOCK_DIMS too, since the
block_dim is part of a module's hash.

    python scripts/warp_aot.py --out DIR [--arch 90] [--ptx-arch 75]
    python scripts/warp_aot.py --out DIR --mjlab PREFIX --mjlab-deps SITE   # mjlab's Go1 task (bench --mjlab)
    WARP_CACHE_PATH=DIR bash scripts/warp_cache.sh pack .devbundle/wcache     # the parts to carry to the GPU
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import warp as wp

# the workloads of scripts/gpu_measurements.sh and train.py, at the smallest size that takes the same code paths
WORKLOADS = [
    ["--scenario", "env", "--task", "climb", "walk", "--worlds", "2", "--steps", "2", "--repeats", "1",
     "--warmup", "1", "--profile", "1"],
    ["--scenario", "env", "--task", "climb", "--worlds", "2", "--steps", "2", "--repeats", "1", "--warmup", "1",
     "--env", "terrain_boxes=true", "terrain_box_tile=0.5"],
    ["--worlds", "2", "--steps", "2", "--repeats", "1", "--warmup", "1", "--terrain", "flat", "climb_grid",
     "climb_boxes", "walk_grid"],
    ["--worlds", "2", "--steps", "2", "--repeats", "1", "--warmup", "1", "--terrain", "flat", "climb_grid",
     "--sim", "use_mujoco_contacts=false"],
    ["--scenario", "train", "--task", "climb", "walk", "--worlds", "2", "--iterations", "1"],
    # the climbing chunks on boxes, and the paper's locked-waist ablation (another MuJoCo model: 12 joints)
    ["--scenario", "train", "--task", "climb", "--worlds", "2", "--iterations", "1", "--env", "terrain_boxes=true"],
    ["--scenario", "train", "--task", "climb", "--worlds", "2", "--iterations", "1", "--env", "waist=false",
     "terrain_boxes=true"],
    ["--worlds", "2", "--steps", "2", "--repeats", "1", "--warmup", "1", "--terrain", "climb_eval"],  # play.py's cells
    # play.py's env: the climbing task on the chimney's meshes (training defaults to boxes)
    ["--scenario", "env", "--task", "climb", "--worlds", "2", "--steps", "2", "--repeats", "1", "--warmup", "1",
     "--env", "terrain_boxes=false"],
]

# train.py runs, for what the benchmark's --env cannot set (nested task keys): the weight assist's kernels, which
# scripts/climb_scratch.sh's recipe turns on (GPU chunk 12 compiled them on the H100)
TRAIN_WORKLOADS = [
    ["--task", "climb", "--num-envs", "2", "--max-iterations", "1", "--set", "env.weight_assist.enabled=true"],
]


# Newton and MuJoCo-Warp launch their tile kernels with a block_dim tuned to the device: 1 on the CPU, 32-128 on a GPU.
# A module's hash (so its cache entry) depends on the block_dim, so the CPU's runs name none of those GPU variants, and
# the default compile below (Warp's block_dim of 256) misses them: an H100 compiled ten such modules for the walking
# grid (thirty-seventh session), at block_dim 32, 64 and 128. Modules launched with an explicit block_dim here are
# compiled for these too.
GPU_BLOCK_DIMS = (32, 64, 128)


def record_tuned_launches() -> dict:
    """From now on, record the modules of the kernels launched with an explicit block_dim (id -> module)."""
    from warp._src import context  # noqa: PLC0415

    tuned, launch = {}, context.launch

    def recording_launch(*args, **kwargs):
        kernel = kwargs.get("kernel", args[0] if args else None)
        if kwargs.get("block_dim", args[12] if len(args) > 12 else None) is not None and kernel is not None:
            tuned[id(kernel.module)] = kernel.module
        return launch(*args, **kwargs)

    context.launch = wp.launch = recording_launch  # launch_tiled calls context.launch
    return tuned


def compile_for_gpu(module, archs: list[int], ptx_arch: int, root: str, block_dim: int | None = None) -> None:
    """One block_dim variant of ``module`` (None: its default) for every architecture, as the GPU's cache holds it."""
    if block_dim is None:
        module_dir = os.path.join(root, module.get_module_identifier())
        wp.compile_aot_module(module, arch=archs, module_dir=module_dir)
        if ptx_arch:
            wp.compile_aot_module(module, arch=ptx_arch, module_dir=module_dir, use_ptx=True)
        return
    # wp.compile_aot_module takes no block_dim; Module._compile does, through the options of that variant
    options = module.resolve_options(wp.config, block_dim=block_dim)
    module_dir = os.path.join(root, module.get_module_identifier(block_dim))
    for arch in archs:
        module._compile(None, module_dir, output_arch=arch, use_ptx=False, options=options)
    if ptx_arch:
        module._compile(None, module_dir, output_arch=ptx_arch, use_ptx=True, options=options)


# the mjlab comparison of kleiyn_newton.bench --mjlab (env step and PPO), run under mjlab's own MuJoCo-Warp
MJLAB_WORKLOAD = ["--worlds", "2", "--steps", "2", "--repeats", "1", "--warmup", "1", "--iterations", "1",
                  "--device", "cpu"]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arch", type=int, nargs="+", default=[90], help="CUDA architectures (90: H100, H200)")
    # Warp loads PTX instead of a cubin when the driver is at least as new as its NVRTC (CUDA 13.4 for warp 1.19),
    # and then compiles for min(device arch, its default PTX arch, 75): write both, the GPU host's driver decides
    p.add_argument("--ptx-arch", type=int, default=75, help="also write PTX for this architecture (0: none)")
    p.add_argument("--out", default="warp_aot_cache", help="a cache tree to unpack over ~/.cache/warp on the GPU")
    p.add_argument("--mjlab", default=None, metavar="PREFIX",
                   help="instead: mjlab's kernels (its pinned MuJoCo-Warp), in a subprocess as the benchmark runs it")
    p.add_argument("--mjlab-deps", default=None, metavar="SITE", help="as kleiyn_newton.bench --mjlab-deps")
    p.add_argument("--in-mjlab", action="store_true", help=argparse.SUPPRESS)  # the subprocess itself
    args = p.parse_args()

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    tuned = record_tuned_launches()
    if args.mjlab:
        import subprocess  # noqa: PLC0415
        import tempfile  # noqa: PLC0415
        from pathlib import Path  # noqa: PLC0415

        from kleiyn_newton.bench import mjlab_pythonpath  # noqa: PLC0415

        with tempfile.TemporaryDirectory() as tmp:
            path = mjlab_pythonpath(args.mjlab, args.mjlab_deps, Path(tmp))
            cmd = [sys.executable, os.path.abspath(__file__), "--in-mjlab", "--out", os.path.abspath(args.out),
                   "--arch", *map(str, args.arch), "--ptx-arch", str(args.ptx_arch)]
            env = {**os.environ, "PYTHONPATH": os.pathsep.join(path), "MUJOCO_GL": "disable"}
            return subprocess.run(cmd, env=env, cwd=tmp).returncode
    if args.in_mjlab:
        from kleiyn_newton import bench_mjlab  # noqa: PLC0415

        print("workload: mjlab", " ".join(MJLAB_WORKLOAD), flush=True)
        bench_mjlab.main(MJLAB_WORKLOAD)
    else:
        from kleiyn_newton import bench  # noqa: PLC0415

        for argv in WORKLOADS:
            print("workload:", " ".join(argv), flush=True)
            bench.main([*argv, "--device", "cpu"])
        import tempfile  # noqa: PLC0415

        import train  # noqa: PLC0415

        for argv in TRAIN_WORKLOADS:
            print("workload: train.py", " ".join(argv), flush=True)
            with tempfile.TemporaryDirectory() as tmp:
                train.main([*argv, "--device", "cpu", "--logdir", tmp])

    from warp._src import context

    # only the modules whose kernels ran: importing Newton registers many more (cloth, soft contacts, ...)
    modules = [m for m in context.user_modules.values() if m.execs]
    variants = [(m, None) for m in modules] + [(m, bd) for m in modules if id(m) in tuned for bd in GPU_BLOCK_DIMS]
    # the same layout as the kernel cache (version/module_id/files), without this machine's CPU objects
    root = os.path.join(args.out, os.path.basename(os.path.normpath(wp.config.kernel_cache_dir)))
    n_tuned = sum(id(m) in tuned for m in modules)
    print(f"compiling {len(modules)} modules for sm_{args.arch} into {root}, and {n_tuned} of them for block_dim "
          f"{'/'.join(map(str, GPU_BLOCK_DIMS))} too", flush=True)
    t0 = time.time()
    failed = 0
    for i, (module, block_dim) in enumerate(variants):
        try:
            compile_for_gpu(module, args.arch, args.ptx_arch, root, block_dim)
        except Exception as e:  # a module without compilable kernels, or one NVRTC rejects: the GPU compiles it
            failed += 1
            print(f"  skipped {module.name} (block_dim {block_dim or 'default'}): {str(e).splitlines()[0][:120]}")
        if (i + 1) % 20 == 0:
            print(f"  {i + 1}/{len(variants)} in {time.time() - t0:.0f} s", flush=True)
    print(f"done: {len(variants) - failed} compiled, {failed} skipped, {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
