"""`occwm bench` with every engine beside the runtime: the JSON layout (runtime, pytorch,
pytorch_streaming, onnxruntime, onnxruntime_streaming, ratio, ratio_to, checks), engines that
cannot run reported as skipped with the reason, and every engine's forecast checked against the
PyTorch reference before it is timed.

ONNX Runtime is an optional extra (scripts/install-bench-extras.sh): its test skips when
onnxruntime-node or Python's onnx is not installed; the skip-with-reason path is tested always.
"""
from __future__ import annotations

import importlib.util
import json
import os

import pytest

OPS = ("observe", "encode", "predict", "rollout_step", "rollout6")


def _source_without_onnxruntime(repo_root, tmp_path):
    """A --source-dir with the PyTorch side but no onnxruntime-node installed."""
    src = tmp_path / "src"
    (src / "benchmarks" / "onnxruntime").mkdir(parents=True)
    (src / "tools").mkdir()
    for rel in ("benchmarks/pytorch_bench.py", "benchmarks/onnx_export.py",
                "benchmarks/onnxruntime/ort_bench.mjs"):
        os.symlink(repo_root / rel, src / rel)
    os.symlink(repo_root / "tools" / "python", src / "tools" / "python")
    return src


def _bench(run_occwm, model, *extra):
    r = run_occwm("bench", "--model", model, "--threads", "1", "--warmup", "1", "--reps", "2",
                  "--load-reps", "1", "--json", *extra, timeout=600)
    return json.loads(r.stdout)


def _assert_timed(engine):
    assert "skipped" not in engine
    for op in OPS:
        assert engine[f"{op}_ms_p50"] > 0


def test_world_model_engines_and_skip_reason(run_occwm, repo_root, tmp_path):
    src = _source_without_onnxruntime(repo_root, tmp_path)
    j = _bench(run_occwm, repo_root / "models" / "roboocc-small.occwm", "--source-dir", src)
    for e in ("runtime", "pytorch", "pytorch_streaming"):
        _assert_timed(j[e])
    assert j["pytorch"]["mode"] == "full" and j["pytorch_streaming"]["mode"] == "streaming"
    assert "StreamState" in j["pytorch_streaming"]["path"]
    for e in ("onnxruntime", "onnxruntime_streaming"):
        assert "onnxruntime-node is not installed" in j[e]["skipped"]
    assert set(j["ratio_to"]) == {"pytorch", "pytorch_streaming"}
    assert j["ratio"]["predict"] == pytest.approx(j["runtime"]["predict_ms_p50"] / j["pytorch"]["predict_ms_p50"])
    # The runtime and PyTorch's streaming path reproduce the full-window reference forecast.
    for e in ("runtime", "pytorch_streaming"):
        assert j["checks"][e]["codes_agree"] >= 0.999, j["checks"][e]
        assert j["checks"][e]["classes_agree"] >= 0.999, j["checks"][e]
    assert j["runs"][0]["pytorch_streaming"] == j["pytorch_streaming"]


def test_geometry_head_model_says_why_engines_are_skipped(run_occwm, repo_root, tmp_path):
    src = _source_without_onnxruntime(repo_root, tmp_path)
    j = _bench(run_occwm, repo_root / "models" / "roboocc-geo-small.occwm", "--source-dir", src)
    _assert_timed(j["runtime"])
    _assert_timed(j["pytorch"])
    assert "geometry-head model" in j["pytorch_streaming"]["skipped"]
    assert "onnxruntime-node is not installed" in j["onnxruntime"]["skipped"]
    assert j["checks"]["runtime"]["classes_agree"] >= 0.999, j["checks"]["runtime"]


def test_no_reference_skips_every_other_engine(run_occwm, repo_root, tmp_path):
    model = tmp_path / "m.occwm"
    model.write_bytes((repo_root / "models" / "roboocc-small.occwm").read_bytes())  # no export beside
    j = _bench(run_occwm, model)
    _assert_timed(j["runtime"])
    assert j["pytorch"] is None and j["ratio"] is None
    assert "no reference export" in j["pytorch_streaming"]["skipped"]
    assert "no reference export" in j["onnxruntime"]["skipped"]


_ORT = "benchmarks/onnxruntime/node_modules/onnxruntime-node/package.json"


def test_onnxruntime_engines_agree_and_are_timed(run_occwm, repo_root):
    if not (repo_root / _ORT).exists() or importlib.util.find_spec("onnx") is None:
        pytest.skip("ONNX Runtime extras not installed (scripts/install-bench-extras.sh)")
    j = _bench(run_occwm, repo_root / "models" / "roboocc-small.occwm", "--source-dir", repo_root)
    for e in ("onnxruntime", "onnxruntime_streaming"):
        _assert_timed(j[e])
        assert j["checks"][e]["codes_agree"] >= 0.999, j["checks"][e]
        assert j["checks"][e]["classes_agree"] >= 0.999, j["checks"][e]
        assert j[e]["intra_op_threads"] == 1 and j[e]["graph_optimization"] == "all"
    assert set(j["ratio_to"]) == {"pytorch", "pytorch_streaming", "onnxruntime", "onnxruntime_streaming"}
    assert j["onnx_export"]["opset"] == 17


def test_onnxruntime_geometry_head(run_occwm, repo_root):
    """The default model: ONNX Runtime runs the traced warp + head; no streaming graph exists."""
    if not (repo_root / _ORT).exists() or importlib.util.find_spec("onnx") is None:
        pytest.skip("ONNX Runtime extras not installed (scripts/install-bench-extras.sh)")
    j = _bench(run_occwm, repo_root / "models" / "roboocc-geo-small.occwm", "--source-dir", repo_root)
    _assert_timed(j["onnxruntime"])
    assert j["checks"]["onnxruntime"]["classes_agree"] >= 0.999, j["checks"]["onnxruntime"]
    assert "geometry-head model" in j["onnxruntime_streaming"]["skipped"]
    assert j["onnx_export"]["kind"] == "geo" and j["onnx_export"]["traced_warp_agrees"] >= 0.999
