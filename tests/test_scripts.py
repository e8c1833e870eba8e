"""scripts/keep_run.sh: a chunk's archive kept under checkpoints/ with only its newest checkpoint, never replaced by
an older one, and one-line errors on what is not such an archive. scripts/devbundle_resplit.sh: the GPU bundle
re-split losslessly, and refused when it lacks one of pyproject's dependencies. scripts/devlite.sh: the trimmed branch
for GPU calls. scripts/multigpu_scaling.sh: issue 9's runs and table, on CPU processes."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _archive(path: Path, run: str, files: dict[str, bytes]) -> Path:
    """A .tgz laid out as scripts/train_chunk.sh packs one: TASK/RUN/<file> for each file."""
    src = path.parent / f"src_{path.stem}"
    for name, data in files.items():
        f = src / run / name
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(data)
    with tarfile.open(path, "w:gz") as tar:
        for name in files:
            tar.add(src / run / name, arcname=f"{run}/{name}")
    return path


def _keep(cwd: Path, *archives: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(REPO / "scripts/keep_run.sh"), *map(str, archives)], cwd=cwd,
                          capture_output=True, text=True)


def test_keep_run_keeps_the_newest_checkpoint_and_every_event_file(tmp_path):
    run = "climb/boxes_lowstd_ramp"  # underscores in the run's name, as the GPU runs have
    first = _archive(tmp_path / "a.tgz", run, {
        "config.json": b"{}", "model_883.pt": b"old", "events.out.tfevents.1.host.0": b"e1"})
    second = _archive(tmp_path / "b.tgz", run, {
        "config.json": b'{"v": 2}', "model_900.pt": b"mid", "model_1000.pt": b"new",
        "events.out.tfevents.1.host.0": b"e1", "events.out.tfevents.2.host.0": b"e2"})
    assert _keep(tmp_path, first).returncode == 0
    (tmp_path / "checkpoints" / run / "model_883.onnx").write_bytes(b"x")  # its exported actor, stale after 883
    done = _keep(tmp_path, second)
    assert done.returncode == 0, done.stderr
    kept = tmp_path / "checkpoints" / run
    # by iteration, not by text: 1000 after 900 and 883; the old checkpoint's ONNX export goes with it
    assert sorted(p.name for p in kept.iterdir()) == [
        "config.json", "events.out.tfevents.1.host.0", "events.out.tfevents.2.host.0", "model_1000.pt"]
    assert (kept / "model_1000.pt").read_bytes() == b"new" and (kept / "config.json").read_bytes() == b'{"v": 2}'

    again = _keep(tmp_path, first)  # an older chunk's archive must not replace the newer checkpoint
    assert again.returncode != 0 and "newer" in again.stderr and len(again.stderr.strip().splitlines()) == 1
    assert (kept / "model_1000.pt").is_file() and not (kept / "model_883.pt").exists()


def test_keep_run_rejects_what_is_not_a_chunk_archive(tmp_path):
    missing = _keep(tmp_path, tmp_path / "nothing.tgz")
    assert missing.returncode != 0 and "no such archive" in missing.stderr
    stray = _archive(tmp_path / "stray.tgz", "climb/braced", {"notes.txt": b"x"})
    bad = _keep(tmp_path, stray)
    assert bad.returncode != 0 and "config.json" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "checkpoints").exists()


def _bundle(root: Path, wheels: list[str], filler: int = 0) -> bytes:
    """A checkout at root (the script, pyproject.toml, git) with .devbundle/ as bundle.sh writes it: a tar of the
    wheels (and ``filler`` bytes more, as a real bundle's size) split into 3 chunks, and the manifest. Returns the
    tar's bytes."""
    (root / "scripts").mkdir(parents=True)
    shutil.copy(REPO / "scripts/devbundle_resplit.sh", root / "scripts")
    shutil.copy(REPO / "pyproject.toml", root)
    subprocess.run(["git", "init", "-q"], cwd=root, check=True)
    subprocess.run(["git", "add", "."], cwd=root, check=True)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        for w in wheels:
            data = w.encode() * 4000  # distinct bytes per wheel, so that a lossy re-split shows
            info = tarfile.TarInfo(w)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
        if filler:
            info = tarfile.TarInfo("filler.whl")
            info.size = filler
            tar.addfile(info, io.BytesIO(bytes(filler)))
    blob = buf.getvalue()
    (root / ".devbundle").mkdir()
    third = len(blob) // 3 + 1
    for i in range(3):
        (root / ".devbundle" / f"p{i:02d}").write_bytes(blob[i * third:(i + 1) * third])
    (root / ".devbundle" / "manifest").write_text("3 /tmp/site\n")
    return blob


# one wheel per pyproject dependency that the GPU host lacks (it has torch, numpy, matplotlib, tensorboard, onnx)
WHEELS = ["warp_lang-1.19.0-py3-none-manylinux_2_28_x86_64.whl", "newton-1.8.0-py3-none-any.whl",
          "mujoco_warp-3.17.0-py3-none-any.whl", "mujoco-3.17.0-cp312-cp312-manylinux_2_28_x86_64.whl",
          "newton_usd_schemas-0.6.0-py3-none-any.whl", "usd_core-26.8-cp312-none-manylinux_2_28_x86_64.whl",
          "rsl_rl_lib-5.5.1-py3-none-any.whl", "tensordict-0.15.7-py3-none-any.whl", "trimesh-5.2.5-py3-none-any.whl"]


def test_devbundle_resplit_keeps_the_bytes_and_counts_the_chunks(tmp_path):
    blob = _bundle(tmp_path, WHEELS)
    done = subprocess.run(["bash", "scripts/devbundle_resplit.sh", "8"], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    chunks = sorted((tmp_path / ".devbundle").glob("p[0-9]*"))
    assert b"".join(c.read_bytes() for c in chunks) == blob
    assert (tmp_path / ".devbundle/manifest").read_text() == f"{len(chunks)} /tmp/site\n"


def test_devbundle_resplit_leaves_room_for_the_tree_and_the_kernel_cache(tmp_path):
    """Without a size: every chunk fits a call's 63 MiB with the tracked tree, and the last one with the kernel
    cache as well (which the last install call carries too), at the largest chunk size that does."""
    mib = 1 << 20
    blob = _bundle(tmp_path, WHEELS, filler=100 * mib)
    (tmp_path / ".devbundle/wcache").mkdir()
    (tmp_path / ".devbundle/wcache/warp_cache.tgz.00").write_bytes(bytes(40 * mib))
    done = subprocess.run(["bash", "scripts/devbundle_resplit.sh"], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    sizes = [c.stat().st_size for c in sorted((tmp_path / ".devbundle").glob("p[0-9]*"))]
    assert sum(sizes) == len(blob) and len(set(sizes[:-1])) == 1
    # the tree (script, pyproject) rounds up to 1 MiB, the cache to 41: 62 MiB per chunk, 21 for the last one
    assert sizes[0] <= 62 * mib and sizes[-1] <= 21 * mib
    size = sizes[0] // mib + 1  # one MiB more would leave a last chunk too large for the cache beside it
    assert len(blob) - (-(-len(blob) // (size * mib)) - 1) * size * mib > 21 * mib


def test_devbundle_resplit_refuses_a_bundle_without_a_dependency(tmp_path):
    # the twelfth session's bundle: no newton-usd-schemas, so add_usd failed on the GPU host
    _bundle(tmp_path, [w for w in WHEELS if not w.startswith("newton_usd_schemas")])
    before = sorted(p.read_bytes() for p in (tmp_path / ".devbundle").glob("p[0-9]*"))
    bad = subprocess.run(["bash", "scripts/devbundle_resplit.sh"], cwd=tmp_path, capture_output=True, text=True)
    assert bad.returncode != 0 and len(bad.stderr.strip().splitlines()) == 1
    assert "newton-usd-schemas==0.6.0" in bad.stderr and "warp" not in bad.stderr
    assert sorted(p.read_bytes() for p in (tmp_path / ".devbundle").glob("p[0-9]*")) == before  # left as it was


def test_devlite_branch_drops_docs_and_unnamed_runs_and_resplits_for_the_smaller_tree(tmp_path):
    mib = 1 << 20
    blob = _bundle(tmp_path, WHEELS, filler=100 * mib)
    shutil.copy(REPO / "scripts/devlite.sh", tmp_path / "scripts")
    for path, size in (("docs/figure.png", 20 * mib), ("checkpoints/climb/a/model_1.pt", 10 * mib),
                       ("checkpoints/walk/w/model_1.pt", mib)):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_bytes(bytes(size))
    (tmp_path / ".gitignore").write_text(".devbundle/\n")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "add", "."], cwd=tmp_path, check=True)
    subprocess.run([*git, "commit", "-qm", "main", "--no-gpg-sign"], cwd=tmp_path, check=True)
    subprocess.run(["git", "branch", "-M", "main"], cwd=tmp_path, check=True)
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t"}
    (tmp_path / "pyproject.toml").write_text((tmp_path / "pyproject.toml").read_text() + "\n")
    dirty = subprocess.run(["bash", "scripts/devlite.sh"], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert dirty.returncode != 0 and "commit first" in dirty.stderr
    subprocess.run(["git", "checkout", "-q", "pyproject.toml"], cwd=tmp_path, check=True)
    missing = subprocess.run(["bash", "scripts/devlite.sh", "checkpoints/walk/nope"], cwd=tmp_path,
                             capture_output=True, text=True, env=env)
    assert missing.returncode != 0 and "no kept run" in missing.stderr
    done = subprocess.run(["bash", "scripts/devlite.sh", "checkpoints/walk/w"], cwd=tmp_path, capture_output=True,
                          text=True, env=env)
    assert done.returncode == 0, done.stderr
    files = subprocess.run(["git", "ls-files"], cwd=tmp_path, capture_output=True, text=True).stdout.split()
    assert "checkpoints/walk/w/model_1.pt" in files
    assert not any(f.startswith(("docs/", "checkpoints/climb")) for f in files)
    assert not (tmp_path / "docs").exists()
    kept = subprocess.run(["git", "ls-tree", "-r", "--name-only", "main"], cwd=tmp_path, capture_output=True,
                          text=True).stdout.split()
    assert "docs/figure.png" in kept  # main is untouched
    sizes = [c.stat().st_size for c in sorted((tmp_path / ".devbundle").glob("p[0-9]*"))]
    assert sum(sizes) == len(blob)
    assert sizes[0] > 63 * mib - 31 * mib  # larger than a chunk beside the full tree (31 MiB) could be


def _median_fps_past_the_first(run: Path) -> float:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    values = []
    for events in run.glob("events.out.tfevents.*"):
        acc = EventAccumulator(str(events))
        acc.Reload()
        values += [e.value for e in sorted(acc.Scalars("Perf/total_fps"), key=lambda e: e.step)]
    return float(np.median(values[1:]))


def test_multigpu_scaling_trains_every_k_and_tabulates_them(tmp_path):
    """scripts/multigpu_scaling.sh (issue 9) on CPU processes: K = 1 and 2 torchrun runs of the same worlds per
    process, each packed for keep_run.sh, and analysis.scaling's table of their samples/s; a second call refuses to
    write into the runs the first one made."""
    # this interpreter's python for the script's; episodes end inside an iteration (Episode/success is logged); an
    # item with brackets, as the recipe's have, reaches train.py as one word
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", "DEVICE": "cpu",
           "WORLDS": "4", "ITERATIONS": "3", "LOGDIR": str(tmp_path / "logs"), "SESSION_S": "100000",
           "SCALING_SET": "env.episode_length_s=0.4 env.randomization.foot_friction=(0.8,0.9)"}
    out = tmp_path / "out"
    done = subprocess.run(["bash", str(REPO / "scripts/multigpu_scaling.sh"), str(out), "10", "1", "2"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    rows = json.loads((out / "scaling" / "scaling.json").read_text())["rows"]
    assert [(r["processes"], r["devices"], r["worlds_per_process"]) for r in rows] == [
        (1, ["cpu"], 4), (2, ["cpu", "cpu"], 4)]
    for r in rows:  # the median of rsl-rl's logged samples/s, read here from the events, past the first iteration
        assert r["samples_per_s"] == pytest.approx(_median_fps_past_the_first(Path(r["run"])))
        assert r["efficiency"] == pytest.approx(r["samples_per_s"] / r["processes"] / rows[0]["samples_per_s"])
    assert (out / "scaling" / "scaling.png").stat().st_size > 0
    assert "| 2 | cpu, cpu | 4 |" in (out / "scaling.log").read_text()  # the table, flushed into the log
    cfg = json.loads((tmp_path / "logs" / "climb" / "k2" / "config.json").read_text())
    assert cfg["env"]["randomization"]["foot_friction"] == [0.8, 0.9] and cfg["processes"] == 2
    for k in (1, 2):
        with tarfile.open(out / f"climb_k{k}.tgz") as tar:
            names = tar.getnames()
        assert f"climb/k{k}/config.json" in names and f"climb/k{k}/model_2.pt" in names
    again = subprocess.run(["bash", str(REPO / "scripts/multigpu_scaling.sh"), str(tmp_path / "out2"), "10", "2"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert again.returncode != 0 and "exists" in again.stderr and len(again.stderr.strip().splitlines()) == 1
    too_long = subprocess.run(["bash", str(REPO / "scripts/multigpu_scaling.sh"), str(tmp_path / "out3"), "5", "3",
                               "4"], cwd=tmp_path, env={**env, "SESSION_S": "540"}, capture_output=True, text=True)
    assert too_long.returncode == 2 and "exceed" in too_long.stderr  # 2 x 5 minutes do not fit one GPU call
