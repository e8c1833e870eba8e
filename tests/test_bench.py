"""The throughput harness at a tiny size on the CPU, so that it cannot rot (real numbers come from the GPU)."""

from __future__ import annotations

import json

from kleiyn_newton import bench
from kleiyn_newton.world import SimConfig


def test_bench_scenarios_write_their_tables(tmp_path):
    out = tmp_path / "stand.json"
    assert bench.main(["--worlds", "2", "--steps", "2", "--repeats", "2", "--warmup", "1", "--device", "cpu",
                       "--json", str(out)]) == 0
    stand = json.loads(out.read_text())
    assert stand[0]["scenario"] == "stand" and stand[0]["env_steps_per_s"] > 0 and stand[0]["graph"]
    assert stand[0]["env_steps_per_s_min"] <= stand[0]["env_steps_per_s"] <= stand[0]["env_steps_per_s_max"]
    assert stand[0]["contacts_per_world"] >= 4  # a standing robot has its four feet on the ground
    assert stand[0]["triangle_pairs_per_world"] is None  # flat ground: MuJoCo's collision, no triangles

    out = tmp_path / "boxes.json"
    assert bench.main(["--worlds", "2", "--steps", "2", "--repeats", "1", "--warmup", "1", "--device", "cpu",
                       "--terrain", "climb_boxes", "--json", str(out)]) == 0
    boxes = json.loads(out.read_text())[0]
    assert boxes["terrain"] == "climb_boxes" and boxes["mujoco_contacts"] and boxes["env_steps_per_s"] > 0
    assert boxes["constraint_rows_per_world"] >= 12  # four feet on the arcs, three rows each

    out = tmp_path / "env.json"
    assert bench.main(["--scenario", "env", "--task", "walk", "--worlds", "2", "--steps", "2", "--repeats", "1",
                       "--warmup", "1", "--device", "cpu", "--profile", "1", "--json", str(out)]) == 0
    env = json.loads(out.read_text())[0]
    assert env["env_steps_per_s"] > 0 and env["raw_physics_steps_per_s"] > 0 and env["env_physics_steps_per_s"] > 0
    assert env["kernel_overhead"] == 1 - env["env_steps_per_s"] / env["env_physics_steps_per_s"]
    assert env["overhead_vs_standing"] == 1 - env["env_steps_per_s"] / env["raw_physics_steps_per_s"]
    profile = env["profile_ms_per_step"]
    names = [row["kernel"] for row in profile]
    assert profile[0]["ms"] >= profile[-1]["ms"] > 0 and len(set(names)) == len(names)
    assert env["graph"]  # the profile ran eagerly, then the graph came back
    assert env["contacts_per_world"] > 0  # robots on the ground touch it
    assert env["triangle_pairs_per_world"] >= 0  # the walking grid is meshes: Newton's pipeline counts them
    assert 1 <= env["solver_iterations_mean"] <= env["solver_iterations_max"] <= SimConfig().iterations  # the cap

    out = tmp_path / "train.json"
    assert bench.main(["--scenario", "train", "--task", "walk", "--worlds", "2", "--iterations", "1", "--warmup",
                       "1", "--device", "cpu", "--json", str(out)]) == 0
    tr = json.loads(out.read_text())[0]
    assert tr["samples_per_iteration"] == 48 and tr["samples_per_s"] > 0 and 0 < tr["collection_share"] < 1


def test_bench_rejects_bad_overrides(capsys):
    import pytest

    with pytest.raises(SystemExit):
        bench.main(["--sim", "warp_speed=9"])
    assert "bad override" in capsys.readouterr().err


def test_mjlab_stand_ins_serve_import_time_use():
    """mjlab derives classes from viser's and calls mediapy at import time; the stand-ins must take both."""
    import abc
    import sys

    from kleiyn_newton import bench_mjlab

    finder = bench_mjlab._StandInFinder()
    sys.meta_path.insert(0, finder)
    try:
        import mediapy  # noqa: PLC0415
        import viser.transforms  # noqa: PLC0415

        mediapy.set_ffmpeg("x")  # a call, not an error

        class Scene(viser.transforms.SO3, abc.ABC):  # a stand-in and an abstract base together
            pass

        assert issubclass(Scene, viser.transforms.SO3)
    finally:
        sys.meta_path.remove(finder)
        for name in [m for m in sys.modules if m.split(".")[0] in bench_mjlab.STAND_INS]:
            del sys.modules[name]


def test_mjlab_comparison_says_why_it_cannot_run(tmp_path, capsys):
    out = tmp_path / "env.json"
    assert bench.main(["--scenario", "env", "--task", "walk", "--worlds", "2", "--steps", "1", "--repeats", "1",
                       "--warmup", "1", "--device", "cpu", "--mjlab", str(tmp_path / "no_mjlab_here"),
                       "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert rows[-1]["scenario"] == "mjlab" and "mjlab" in rows[-1]["error"]
    assert "mjlab could not run" in capsys.readouterr().out
