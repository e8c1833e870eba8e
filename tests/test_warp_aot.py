"""scripts/warp_aot.py's block_dim variants: a module launched with an explicit block_dim (on the CPU Warp runs it at
block_dim 1) is recorded, and compiled for the GPU under the cache entry that a GPU launch at that block_dim looks up,
which Warp names by the module's hash for that block_dim (not the default's)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import warp as wp
from warp._src import context

REPO = Path(__file__).resolve().parents[1]


def _warp_aot():
    spec = importlib.util.spec_from_file_location("warp_aot", REPO / "scripts" / "warp_aot.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@wp.kernel(module="unique")
def _scaled(a: wp.array[float], out: wp.array[float]):
    i = wp.tid()
    out[i] = 2.0 * a[i]


@wp.kernel(module="unique")
def _shifted(a: wp.array[float], out: wp.array[float]):
    i = wp.tid()
    out[i] = a[i] + 1.0


def test_modules_launched_with_a_block_dim_get_that_variant_compiled(tmp_path, monkeypatch):
    aot = _warp_aot()
    monkeypatch.setattr(context, "launch", context.launch)  # restored after the test: the recorder replaces both
    monkeypatch.setattr(wp, "launch", wp.launch)
    tuned = aot.record_tuned_launches()
    a = wp.array([1.0, 2.0, 3.0], dtype=float, device="cpu")
    out = wp.zeros_like(a)
    wp.launch(_scaled, dim=3, inputs=[a, out], block_dim=64, device="cpu")
    assert out.numpy().tolist() == [2.0, 4.0, 6.0]  # the recorder still launches
    wp.launch(_shifted, dim=3, inputs=[a, out], device="cpu")
    assert set(tuned) == {id(_scaled.module)}

    module = _scaled.module
    assert module.get_module_identifier(64) != module.get_module_identifier()  # the block_dim is in the hash
    aot.compile_for_gpu(module, [90], 0, str(tmp_path), block_dim=64)
    name = module.get_module_identifier(64)
    assert (tmp_path / name / f"{name}.sm90.cubin").stat().st_size > 0
    assert (tmp_path / name / f"{name}.meta").exists()
