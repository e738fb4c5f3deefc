"""Golden vectors (tests/golden, occwm.golden): present, small, reproducible, and passed by a
fresh float32 forward pass the way a runtime parity test checks them.

Regenerating `paper` takes ~1 min on the shared machine; it runs only with OCCWM_GOLDEN_FULL=1
(its weights and a float32 forward pass are checked always).
"""
import json
import os
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm import golden  # noqa: E402
from occwm.export import exported_state, load_safetensors, tensor_table  # noqa: E402

torch.set_num_threads(1)

GOLDEN = Path(__file__).resolve().parents[2] / "tests" / "golden"
FILES = ["inputs.safetensors", "small/golden.safetensors", "small/model.json", "small/model-occworld.json",
         "small/model-ccsa-only.json", "small/model-hsta-only.json", "paper/golden.safetensors", "paper/model.json"]


def test_committed_files_are_there_and_small():
    sizes = {f: (GOLDEN / f).stat().st_size for f in FILES}
    assert sum(sizes.values()) < 2.2e6, sizes


def test_inputs_cover_every_label():
    inp, meta = load_safetensors(GOLDEN / "inputs.safetensors")
    labels = inp["labels"]
    assert labels.shape == (golden.FRAMES, 60, 60, 36) and labels.dtype == torch.uint8
    assert set(labels.unique().tolist()) == set(range(12)) | {255}
    assert inp["pose_encoding"].shape == (golden.FRAMES + golden.AR_EXTRA, 18)
    assert meta["golden_version"] == str(golden.GOLDEN_VERSION)


def test_generator_is_the_documented_one():
    # Values a C++ implementation of docs/export-format.md "Golden weights" must reproduce.
    assert golden.fnv1a64("") == 0xCBF29CE484222325
    assert golden.fnv1a64("a") == 0xAF63DC4C8601EC8C
    import numpy as np
    assert int(golden.splitmix64(np.array([0], dtype=np.uint64))[0]) == 0xE220A8397B1DCDAF
    v = golden.golden_value("head.proj.weight", (512, 32))
    assert v.dtype == torch.float32 and float(v.abs().max()) <= 2.0 ** -3  # fan_in 32 -> scale 2^-3
    assert torch.equal(v * 2.0 ** 3 * 32768, (v * 2.0 ** 3 * 32768).round())  # k/32768 times the scale


@pytest.mark.parametrize("preset,variant", [("small", "roboocc"), ("small", "occworld"), ("small", "ccsa-only"),
                                            ("small", "hsta-only"), ("paper", "roboocc")])
def test_weights_match_the_committed_checksums(preset, variant):
    name = "model.json" if variant == "roboocc" else f"model-{variant}.json"
    doc = json.loads((GOLDEN / preset / name).read_text())
    cfg, tok, world = golden.build_models(preset, variant)
    assert doc["config"] == json.loads(json.dumps(cfg.to_dict()))
    assert doc["tokenizer"]["tensors"] == tensor_table(exported_state(tok))
    assert doc["world_model"]["tensors"] == tensor_table(exported_state(world))


def assert_same_golden(fresh: Path, committed: Path, files):
    """Regenerated golden data must match the committed files: JSON and integer tensors
    exactly, floating-point tensors to a few ulps. Bit-identical floats cannot be required:
    the same float64 computation rounds differently with other BLAS kernels or thread
    settings (OMP_NUM_THREADS=1 alone changed the last bits here)."""
    for f in files:
        if f.endswith(".json"):
            assert json.loads((fresh / f).read_text()) == json.loads((committed / f).read_text()), f
            continue
        a, meta_a = load_safetensors(fresh / f)
        b, meta_b = load_safetensors(committed / f)
        assert meta_a.keys() == meta_b.keys(), f
        for key in meta_a:
            if key.endswith("_max_abs"):  # a measured float64 discrepancy, ~1e-15 either way
                assert float(meta_a[key]) < 1e-9 and float(meta_b[key]) < 1e-9, (f, key)
            else:
                assert meta_a[key] == meta_b[key], (f, key)
        assert a.keys() == b.keys(), f
        for name in a:
            x, y = a[name], b[name]
            assert x.dtype == y.dtype and x.shape == y.shape, (f, name)
            if x.is_floating_point():
                tol = 1e-3 if x.dtype == torch.float16 else 1e-5
                torch.testing.assert_close(x, y, rtol=tol, atol=tol, msg=f"{f}:{name}")
            else:
                assert torch.equal(x, y), (f, name)


def test_small_regenerates_identically(tmp_path):
    golden.generate(tmp_path, ("small",))
    assert_same_golden(tmp_path, GOLDEN, ["inputs.safetensors"] + [f for f in FILES if f.startswith("small/")])


@pytest.mark.skipif(not os.environ.get("OCCWM_GOLDEN_FULL"), reason="slow: set OCCWM_GOLDEN_FULL=1")
def test_paper_regenerates_identically(tmp_path):
    golden.generate(tmp_path, ("paper",))
    assert_same_golden(tmp_path, GOLDEN, [f for f in FILES if f.startswith("paper/")])


@pytest.mark.parametrize("preset", ["small", "paper"])
def test_float32_forward_passes_the_parity_check(preset):
    report = golden.verify(GOLDEN, preset)
    assert report and max(report.values()) < 1e-4


def test_golden_contents():
    ref, meta = load_safetensors(GOLDEN / "small" / "golden.safetensors")
    assert ref["tokenizer.tokens"].shape == (golden.FRAMES, 30, 30)
    assert ref["world.pred_tokens"].shape == (golden.FRAMES, 30, 30)
    assert ref["world.ar.pred_tokens"].shape == (golden.AR_EXTRA, 30, 30)
    assert ref["world.logits.probe"].shape == (2, 512, 9)
    assert ref["world.encoder.layers.0.hsta.probe"].shape == (2, 32, 9)
    assert ref["world.encoder.layers.0.ccsa.stats"].shape == (golden.FRAMES, 32, 2)
    assert ref["tokenizer.decoder.probe"].shape == (1, 12, 9, 36)
    assert ref["tokenizer.recon.classes_frame0"].shape == (60, 60, 36)
    assert len(json.loads(meta["world.forecast.class_sha256"])) == golden.FRAMES
    assert float(meta["world.stream_vs_full_max_abs"]) < 1e-10  # streaming == full in float64
    for v in ("occworld", "ccsa-only", "hsta-only"):
        assert f"variant.{v}.pred_tokens" in ref
