"""The runtime's Python binding (occwm_runtime, bindings/python) against the C++ CLI.

ctest sets OCCWM_RUNTIME_PYTHON to the build's python/ directory; when the binding is built
(the normal build with pybind11-dev), every test here runs; a missing module then fails. By hand:

    PYTHONPATH=tools/python:build/python /usr/bin/python3 -m pytest -q tests/python/test_binding.py

Checked: forecasts equal `occwm predict` bit for bit (next and autoregressive, a world model
and the geometry-head default), `occwm.evaluate --backend runtime` equals `occwm eval --model`,
outputs written in place, the GIL released during a step, every refused call raised with the
runtime's message and leaving the session as it was.
"""
from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from occwm import sequence as occseq

if not os.environ.get("OCCWM_RUNTIME_PYTHON"):
    pytest.importorskip("occwm_runtime", reason="the binding is not built (needs pybind11-dev)")
from occwm import runtime  # noqa: E402

MODELS = ["roboocc-small.occwm", "roboocc-geo-small.occwm"]


@pytest.fixture(scope="module")
def scene(tmp_path_factory, run_occwm):
    out = tmp_path_factory.mktemp("binding-data")
    run_occwm("synth", "--split", "tiny", "--seed", "3", "--frames", "20", "--out", str(out), "--quiet")
    return out


@pytest.fixture(scope="module")
def seq_path(scene) -> Path:
    return sorted((scene / "val").glob("*.occseq"))[0]


def pose(f):
    return (f.cam_to_world, f.grid_to_world)


@pytest.fixture(scope="module", params=MODELS)
def model_path(request, repo_root) -> Path:
    return repo_root / "models" / request.param


def cli_forecast(run_occwm, tmp_path, model_path, seq_path, task) -> list:
    run_occwm("predict", "--model", str(model_path), "--sequence", str(seq_path), "--task", task,
              "--out", str(tmp_path), "--render-frames", "0")
    (out,) = tmp_path.glob(f"*.{task}.occseq")
    return occseq.read_sequence(out).frames


def test_model_properties(repo_root, run_occwm):
    m = runtime.Model.load(str(repo_root / "models" / "roboocc-geo-small.occwm"))
    assert m.grid == (60, 60, 36) and m.token_shape == (30, 30)
    assert m.voxel_count == 60 * 60 * 36 and m.num_classes == 12 and m.has_world_model
    assert m.format_version == "1.2" and m.history_window == 16
    assert run_occwm("--version").stdout.strip() == f"occwm {runtime.__version__}"


def test_next_equals_cli_bit_for_bit(run_occwm, tmp_path, model_path, seq_path):
    cli = cli_forecast(run_occwm, tmp_path, model_path, seq_path, "next")
    frames = occseq.read_sequence(seq_path).frames
    s = runtime.Session(runtime.Model.load(str(model_path)), threads=1, max_rollout=1)
    assert len(cli) == 16
    for t, fc in enumerate(cli):
        s.observe(frames[t].labels, pose(frames[t]))
        pred = s.predict(pose(frames[t + 1]))
        assert fc.index == frames[t + 1].index
        assert pred.dtype == np.uint8 and pred.shape == frames[0].labels.shape
        assert np.array_equal(pred, fc.labels), f"forecast {t} differs from the CLI's"


def test_rollout_equals_cli_bit_for_bit(run_occwm, tmp_path, model_path, seq_path):
    cli = cli_forecast(run_occwm, tmp_path, model_path, seq_path, "autoregressive")
    frames = occseq.read_sequence(seq_path).frames
    s = runtime.Session(runtime.Model.load(str(model_path)), threads=2, max_rollout=6, world_model=True)
    for f in frames[:6]:
        s.observe(f.labels, pose(f))
    labels, tokens = s.rollout([pose(f) for f in frames[6:12]], tokens=True)
    assert labels.shape == (6, 60, 60, 36) and tokens.shape == (6, 30, 30) and tokens.dtype == np.int32
    assert len(cli) == 6
    for k, fc in enumerate(cli):
        assert np.array_equal(labels[k], fc.labels), f"rollout step {k + 1} differs from the CLI's"


def test_out_is_written_in_place_and_inputs_need_not_be_contiguous(repo_root, seq_path):
    frames = occseq.read_sequence(seq_path).frames
    m = runtime.Model.load(str(repo_root / "models" / "roboocc-small.occwm"))
    a, b = runtime.Session(m), runtime.Session(m)
    buf = np.empty(m.grid, np.uint8)
    a.observe(frames[0].labels, pose(frames[0]))
    got = a.predict(pose(frames[1]), out=buf)
    assert got is buf
    # A Fortran-ordered copy of the same labels (converted by the binding) and a Pose object.
    b.observe(np.asfortranarray(frames[0].labels), runtime.Pose(*pose(frames[0])))
    assert np.array_equal(b.predict(runtime.Pose(*pose(frames[1]))), buf)
    tokens = a.encode(frames[0].labels)
    assert tokens.shape == m.token_shape and a.decode(tokens).shape == m.grid
    with pytest.raises(ValueError, match="C-contiguous uint8 array of 129600"):
        a.predict(pose(frames[1]), out=np.empty(10, np.uint8))


def test_refused_calls_raise_and_change_nothing(repo_root, seq_path, tmp_path):
    frames = occseq.read_sequence(seq_path).frames
    m = runtime.Model.load(str(repo_root / "models" / "roboocc-geo-small.occwm"))
    s, twin = runtime.Session(m, max_rollout=2), runtime.Session(m, max_rollout=2)
    with pytest.raises(runtime.Error, match="failed precondition: .*observe"):
        s.predict(pose(frames[1]))
    s.observe(frames[0].labels, pose(frames[0]))
    twin.observe(frames[0].labels, pose(frames[0]))
    bad = frames[1].labels.copy()
    bad.flat[7] = 200
    with pytest.raises(runtime.Error, match="invalid argument: labels: voxel 7 is 200"):
        s.observe(bad, pose(frames[1]))
    skew = frames[1].cam_to_world.copy()
    skew[0, 0] = 3.0
    with pytest.raises(runtime.Error, match="invalid argument"):
        s.observe(frames[1].labels, (skew, frames[1].grid_to_world))
    with pytest.raises(runtime.Error, match="out of range"):
        s.rollout([pose(f) for f in frames[1:4]])
    with pytest.raises(ValueError, match="129600"):
        s.observe(frames[1].labels[:10], pose(frames[1]))
    with pytest.raises(ValueError, match="4x4"):
        s.observe(frames[1].labels, (np.eye(3), np.eye(4)))
    assert s.frames_observed == twin.frames_observed == 1
    assert np.array_equal(s.predict(pose(frames[1])), twin.predict(pose(frames[1])))
    with pytest.raises(Exception, match="no-such-model.occwm"):
        runtime.Model.load(str(tmp_path / "no-such-model.occwm"))
    garbage = tmp_path / "garbage.occwm"
    garbage.write_bytes(b"not a model" * 10)
    with pytest.raises(Exception, match="garbage.occwm"):
        runtime.Model.load(str(garbage))
    with pytest.raises(ValueError, match="isa"):
        runtime.Session(m, isa="sse9")
    with pytest.raises(ValueError, match="precision"):
        runtime.Session(m, precision="fp8")


def test_snapshot_restores_bit_for_bit_and_refusals_name_the_problem(repo_root, seq_path, tmp_path,
                                                                    run_occwm):
    """A session saved after 6 frames and restored (from bytes and from a file) forecasts as the
    uninterrupted one; another model's session and a damaged file are refused by name."""
    frames = occseq.read_sequence(seq_path).frames
    m = runtime.Model.load(str(repo_root / "models" / "roboocc-aligned-small.occwm"))
    a = runtime.Session(m)
    for f in frames[:6]:
        a.observe(f.labels, pose(f))
    data = a.save_snapshot()
    assert isinstance(data, bytes) and data[4:8] == b"OCSN"
    path = tmp_path / "a.occsnap"
    a.save_snapshot(path)
    info = json.loads(run_occwm("inspect", str(path), "--json").stdout)
    assert (info["kind"], info["model"]["name"], info["frames_observed"], info["world_steps"]) == (
        "session snapshot", "roboocc-aligned-small", 6, 5)
    assert info["file_bytes"] == len(data) and info["world_model"] is True
    b, c = runtime.Session(m), runtime.Session(m)
    b.restore_snapshot(data)
    c.restore_snapshot(path)
    assert b.frames_observed == c.frames_observed == 6
    for f in frames[6:9]:
        for s in (a, b, c):
            s.observe(f.labels, pose(f))
    future = [pose(f) for f in frames[9:12]]
    want = a.rollout(future)
    assert np.array_equal(want, b.rollout(future))
    assert np.array_equal(want, c.rollout(future))
    small = runtime.Session(runtime.Model.load(str(repo_root / "models" / "roboocc-small.occwm")))
    with pytest.raises(RuntimeError, match="taken with model 'roboocc-aligned-small'"):
        small.restore_snapshot(data)
    damaged = bytearray(data)
    damaged[len(damaged) // 2] ^= 4
    with pytest.raises(RuntimeError, match="checksum mismatch"):
        b.restore_snapshot(bytes(damaged))
    assert b.frames_observed == 9
    with pytest.raises(RuntimeError, match="missing.occsnap"):
        b.restore_snapshot(tmp_path / "missing.occsnap")


def test_perception_fault_policies(repo_root, seq_path):
    """A relocalisation jump resets (default) or is refused; an all-unknown frame is skipped;
    the outcome and the counters are visible."""
    frames = occseq.read_sequence(seq_path).frames
    m = runtime.Model.load(str(repo_root / "models" / "roboocc-aligned-small.occwm"))
    s = runtime.Session(m)
    assert s.last_observe == "none"
    for f in frames[:3]:
        s.observe(f.labels, pose(f))
    assert s.last_observe == "observed"
    far = frames[3].cam_to_world.copy(), frames[3].grid_to_world.copy()
    far[0][0, 3] += 4.0
    far[1][0, 3] += 4.0
    s.observe(frames[3].labels, far)
    assert (s.last_observe, s.frames_observed) == ("reset-by-pose-jump", 1)
    s.observe(np.full_like(frames[4].labels, 255), far)
    assert (s.last_observe, s.frames_observed) == ("skipped-unknown-frame", 1)
    assert s.faults == {"pose_jump_resets": 1, "pose_jumps_refused": 0, "unknown_frames_skipped": 1}
    strict = runtime.Session(m, pose_jump="refuse", pose_jump_translation_m=0.5)
    strict.observe(frames[0].labels, pose(frames[0]))
    with pytest.raises(runtime.Error, match="failed precondition: .*relocalisation"):
        strict.observe(frames[3].labels, far)
    assert strict.frames_observed == 1 and strict.faults["pose_jumps_refused"] == 1
    with pytest.raises(ValueError, match="pose_jump"):
        runtime.Session(m, pose_jump="teleport")
    with pytest.raises(ValueError, match="unknown_frame"):
        runtime.Session(m, unknown_frame="guess")


def test_bf16_session_forecasts_near_fp32(repo_root, seq_path):
    frames = occseq.read_sequence(seq_path).frames
    m = runtime.Model.load(str(repo_root / "models" / "roboocc-small.occwm"))
    s32, s16 = (runtime.Session(m, precision=p) for p in ("fp32", "bf16"))
    assert (s32.precision, s16.precision) == ("fp32", "bf16")
    for f in frames[:8]:
        for s in (s32, s16):
            s.observe(f.labels, pose(f))
    (l32, t32), (l16, t16) = (s.predict(pose(frames[8]), tokens=True) for s in (s32, s16))
    assert np.mean(l32 == l16) >= 0.98
    assert np.mean(t32 == t16) >= 0.9


def test_default_model_without_the_world_model(repo_root, seq_path):
    """world_model=None (the default) lets the model decide: the warp-only geometry model runs
    without it, with the labels of an explicit world_model=True session."""
    frames = occseq.read_sequence(seq_path).frames
    m = runtime.Model.load(str(repo_root / "models" / "roboocc-geo-small.occwm"))
    auto = runtime.Session(m)
    on, off = runtime.Session(m, world_model=True), runtime.Session(m, world_model=False)
    assert (auto.world_model, on.world_model, off.world_model) == (False, True, False)
    assert auto.arena_size == off.arena_size < on.arena_size
    for f in frames[:8]:
        for s in (auto, on, off):
            s.observe(f.labels, pose(f))
    future = [pose(f) for f in frames[8:11]]
    want = on.rollout(future)
    assert np.array_equal(want, off.rollout(future))
    assert np.array_equal(want, auto.rollout(future))
    with pytest.raises(runtime.Error, match="failed precondition: .*world model"):
        off.predict(pose(frames[8]), tokens=True)
    small = runtime.Model.load(str(repo_root / "models" / "roboocc-small.occwm"))
    assert runtime.Session(small).world_model
    with pytest.raises(ValueError, match="world_model"):
        runtime.Session(small, world_model=False)


def test_gil_released_and_threads_share_a_model(repo_root, seq_path):
    frames = occseq.read_sequence(seq_path).frames
    m = runtime.Model.load(str(repo_root / "models" / "roboocc-geo-small.occwm"))
    sessions = [runtime.Session(m, max_rollout=6) for _ in range(2)]
    for s in sessions:
        for f in frames[:6]:
            s.observe(f.labels, pose(f))
    future = [pose(f) for f in frames[6:12]]
    results = [None, None]

    def work(i):
        results[i] = sessions[i].rollout(future)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    ticks = 0
    start = time.perf_counter()
    for t in threads:
        t.start()
    while any(t.is_alive() for t in threads):
        ticks += 1  # runs only while the workers are inside the runtime without the GIL
        time.sleep(0.001)
    took = time.perf_counter() - start
    assert np.array_equal(results[0], results[1])
    # With the GIL held through the rollouts this loop could not run during them at all.
    assert ticks >= 20, f"the main thread ran {ticks} times in {took:.2f} s of rollouts"


def test_evaluate_backend_runtime_equals_cli_eval(repo_root, scene, run_occwm_json, tmp_path):
    from occwm import evaluate

    model = repo_root / "models" / "roboocc-geo-small.occwm"
    for task in ("next", "autoregressive"):
        out = tmp_path / f"{task}.json"
        evaluate.main(["--backend", "runtime", "--model", str(model), "--task", task, "--data", str(scene),
                       "--no-baselines", "--json", str(out)])
        py = json.loads(out.read_text())
        cpp = run_occwm_json("eval", "--model", str(model), "--task", task, "--data", str(scene), "--json")
        assert py["backend"] == "runtime" and py["scenes"] == cpp["scenes"] == 2
        assert py["iou"] == pytest.approx(cpp["iou"], abs=1e-9)
        assert py["miou"] == pytest.approx(cpp["miou"], abs=1e-9)
        if task == "autoregressive":
            for a, b in zip(py["steps"], cpp["steps"]):
                assert a["iou"] == pytest.approx(b["iou"], abs=1e-9)


@pytest.fixture(scope="module")
def obs_scene(tmp_path_factory, run_occwm):
    """Files with the observation channel: observed labels, drifting believed poses."""
    out = tmp_path_factory.mktemp("binding-obs")
    run_occwm("synth", "--split", "tiny", "--seed", "6", "--frames", "17", "--observer", "view",
              "--odometry-drift", "--threads", "1", "--out", str(out), "--quiet")
    return out


@pytest.mark.parametrize("task,region", [("next", "unseen"), ("autoregressive", "whole"),
                                         ("autoregressive", "unseen")])
def test_evaluate_backend_runtime_equals_cli_eval_with_observation(repo_root, obs_scene, run_occwm_json,
                                                                   tmp_path, task, region):
    """On files with the observation channel the binding's sessions are fed what
    `occwm eval --model` feeds its runtime and scored on the same voxels (region unseen from the
    same masks): the same counts."""
    from occwm import evaluate

    data = obs_scene
    model = repo_root / "models" / "roboocc-geo-small.occwm"
    out = tmp_path / "out.json"
    evaluate.main(["--backend", "runtime", "--model", str(model), "--task", task, "--data", str(data),
                   "--region", region, "--no-baselines", "--json", str(out)])
    py = json.loads(out.read_text())
    cpp = run_occwm_json("eval", "--model", str(model), "--task", task, "--data", str(data), "--region", region,
                         "--json", "--threads", "1")
    assert py["region"] == cpp["region"] == region
    assert py["voxels"] == cpp["voxels"]
    assert py["iou"] == pytest.approx(cpp["iou"], abs=1e-9)
    assert py["miou"] == pytest.approx(cpp["miou"], abs=1e-9)
    if task == "autoregressive":
        for a, b in zip(py["steps"], cpp["steps"]):
            assert a["voxels"] == b["voxels"]
            assert a["iou"] == pytest.approx(b["iou"], abs=1e-9)


@pytest.fixture(scope="module")
def people_seq(tmp_path_factory, run_occwm) -> Path:
    out = tmp_path_factory.mktemp("binding-people")
    run_occwm("synth", "--track", "tiny-people", "--seed", "3", "--frames", "20", "--only", "val",
              "--out", str(out), "--quiet")
    return sorted((out / "val").glob("*.occseq"))[0]


def test_aligned_model_equals_cli_and_refuses_tokens(run_occwm, tmp_path, repo_root, people_seq):
    """The aligned model (format 1.4, no tokenizer) through the binding: next-state and rollout
    forecasts equal `occwm predict`'s bit for bit (on the people track: the model's 13 classes
    are the data's, so neither restricts them); token calls raise with the runtime's message."""
    seq_path = people_seq
    path = repo_root / "models" / "roboocc-aligned-small.occwm"
    m = runtime.Model.load(str(path))
    assert m.format_version == "1.4" and m.num_classes == 13 and m.has_world_model
    frames = occseq.read_sequence(seq_path).frames
    (tmp_path / "next").mkdir()
    (tmp_path / "ar").mkdir()
    cli = cli_forecast(run_occwm, tmp_path / "next", path, seq_path, "next")
    s = runtime.Session(m, threads=1, max_rollout=6)
    for t, fc in enumerate(cli):
        s.observe(frames[t].labels, pose(frames[t]))
        assert np.array_equal(s.predict(pose(frames[t + 1])), fc.labels), f"forecast {t}"
    cli = cli_forecast(run_occwm, tmp_path / "ar", path, seq_path, "autoregressive")
    s = runtime.Session(m, threads=2, max_rollout=6)
    for f in frames[:6]:
        s.observe(f.labels, pose(f))
    labels = s.rollout([pose(f) for f in frames[6:12]])
    for k, fc in enumerate(cli):
        assert np.array_equal(labels[k], fc.labels), f"rollout step {k + 1}"
    with pytest.raises(Exception, match="no tokenizer"):
        s.encode(frames[0].labels)
    with pytest.raises(Exception, match="no tokens"):
        s.predict(pose(frames[7]), tokens=True)
