"""scripts/keep_run.sh: a chunk's archive kept under checkpoints/ with only its newest checkpoint, never replaced by
an older one, and one-line errors on what is not such an archive."""

from __future__ import annotations

import subprocess
import tarfile
from pathlib import Path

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
    done = _keep(tmp_path, second)
    assert done.returncode == 0, done.stderr
    kept = tmp_path / "checkpoints" / run
    # by iteration, not by text: 1000 after 900 and 883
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
