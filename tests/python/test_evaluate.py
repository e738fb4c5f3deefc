"""occwm.evaluate on tiny data: JSON keys, sane values, tables, and the C++ tool agreeing.

The models are tiny random-init ones (the numbers are meaningless; the plumbing is what is
checked): the learned rows must be scored exactly as `occwm eval --pred` scores the same
forecast files, and the baseline rows must be the C++ baselines on the same frames.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_same_eval
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm import evaluate, metrics, protocol  # noqa: E402
from occwm.classes import SEMANTIC_NAMES  # noqa: E402
from occwm.model import OccTokenizer, RoboOccWorld  # noqa: E402
from occwm.train.common import model_config, model_file_payload  # noqa: E402
from occwm.train.data import read_scene, split_files  # noqa: E402

torch.set_num_threads(1)

TINY = {"tokenizer": {"class_embed_dim": 2, "decoder_voxel_dim": 2, "channels": [8, 16], "num_res_blocks": 1,
                      "num_groups": 4},
        "world_model": {"dim": 16, "enc_layers": 1, "mid_blocks": 1, "dec_layers": 1, "num_heads": 2, "ffn_dim": 32,
                        "pose_hidden": 16, "mid_groups": 4}}


@pytest.fixture(scope="module")
def setup(tmp_path_factory, run_occwm, occwm_bin):
    d = tmp_path_factory.mktemp("eval")
    run_occwm("synth", "--split", "tiny", "--seed", "2", "--frames", "20", "--threads", "1", "--quiet",
              "--out", d / "data", timeout=300)
    torch.manual_seed(0)
    cfg = model_config("small", "roboocc", json.dumps(TINY))
    tok = OccTokenizer(cfg.tokenizer)
    tmf = model_file_payload("tokenizer", tok, cfg, 0, {})
    torch.save(tmf, d / "tokenizer.pt")
    for variant in ("roboocc", "occworld"):
        wcfg = model_config("small", variant, json.dumps(TINY))
        w = RoboOccWorld(wcfg.world_model)
        w.load_codebook(tok.codebook.embedding.weight.detach())
        torch.save(model_file_payload("world_model", w, wcfg, 0, {"tokenizer_hash": tmf["hash"]}), d / f"{variant}.pt")
    return d, occwm_bin


def run(setup, *args):
    d, binary = setup
    out = d / "out.json"
    res = evaluate.main(["--data", str(d / "data"), "--tokenizer", str(d / "tokenizer.pt"),
                         "--occwm-bin", str(binary), "--json", str(out), *map(str, args)])
    assert json.loads(out.read_text()) == json.loads(json.dumps(res))
    return res


def check_scores(r):
    assert set(r["per_class_iou"]) == set(SEMANTIC_NAMES)
    for v in [r["iou"], r["miou"], *r["per_class_iou"].values()]:
        assert v is None or 0.0 <= v <= 100.0
    assert r["absent_classes"] == [n for n in SEMANTIC_NAMES if r["per_class_iou"][n] is None]


def test_next_matches_cpp(setup, run_occwm_json, capsys):
    d, _ = setup
    res = run(setup, "--task", "next", "--world", d / "roboocc.pt", "--save-pred", d / "pred")
    assert res["task"] == "next" and res["method"] == "roboocc" and res["units"] == "percent"
    assert res["scenes"] == 2 and res["frames_evaluated"] == 32
    assert list(res["methods"]) == ["recon", "copy-last", "pose-warp", "history-vote", "roboocc"]
    for r in res["methods"].values():
        check_scores(r)
    # The learned row scored by the C++ tool from the saved forecast files: identical numbers.
    cpp = run_occwm_json("eval", "--pred", d / "pred" / "roboocc", "--data", d / "pred" / "gt", "--json")
    for k in ("iou", "miou", "per_class_iou", "voxels", "frames_evaluated", "absent_classes"):
        assert cpp[k] == res[k], k
    # The baseline rows are the C++ baselines on the original data.
    base = run_occwm_json("eval", "--baseline", "pose-warp", "--task", "next", "--data", d / "data", "--json")
    assert base["iou"] == res["methods"]["pose-warp"]["iou"] and base["miou"] == res["methods"]["pose-warp"]["miou"]
    md = capsys.readouterr().out
    assert "| Method | ceiling |" in md and "| tokenizer (recon) |" in md and "| pose-warp |" in md


def test_autoregressive_two_variants(setup, capsys):
    d, _ = setup
    res = run(setup, "--task", "autoregressive", "--world", d / "roboocc.pt", "--world", f"baseline={d / 'occworld.pt'}")
    assert res["task"] == "autoregressive" and res["method"] == "roboocc"
    assert list(res["methods"]) == ["copy-last", "pose-warp", "history-vote", "roboocc", "baseline"]
    for r in res["methods"].values():
        check_scores(r)
        assert [s["step"] for s in r["steps"]] == [1, 2, 3, 4, 5, 6]
        assert set(r["pooled"]) == {"iou", "miou", "per_class_iou"}
        ious = [s["iou"] for s in r["steps"] if s["iou"] is not None]
        assert r["iou"] == pytest.approx(sum(ious) / len(ious))
    md = capsys.readouterr().out
    assert "Step 6 mIoU" in md and "Ablation" in md and "| baseline | occworld | - | - |" in md
    assert "| roboocc | roboocc | yes | yes |" in md


def test_sliding_windows(setup):
    d, _ = setup
    res = run(setup, "--task", "next", "--world", d / "roboocc.pt", "--sliding", "--stride", "3",
              "--baselines", "copy-last")
    # 20 frames: windows of 17 at starts 0 and 3, in each of the 2 val scenes
    assert res["sliding"] and res["windows"] == 4 and res["frames_evaluated"] == 64
    assert res["methods"]["copy-last"]["frames_evaluated"] == 64  # the C++ baseline saw the same windows


def test_recon_task(setup):
    d, _ = setup
    res = evaluate.main(["--data", str(d / "data"), "--tokenizer", str(d / "tokenizer.pt"), "--task", "recon"])
    assert res["task"] == "recon" and res["frames_evaluated"] == 40
    check_scores(res)


def test_wrong_tokenizer_is_refused(setup, tmp_path):
    d, _ = setup
    torch.manual_seed(5)
    cfg = model_config("small", "roboocc", json.dumps(TINY))
    torch.save(model_file_payload("tokenizer", OccTokenizer(cfg.tokenizer), cfg, 0, {}), tmp_path / "other.pt")
    with pytest.raises(SystemExit):
        evaluate.main(["--data", str(d / "data"), "--tokenizer", str(tmp_path / "other.pt"),
                       "--world", str(d / "roboocc.pt"), "--no-baselines"])


# ---------------------------------------------------------------------------------------------
# The observation channel (sequence format 1.2): methods are fed the observed labels and the
# believed poses (the target's pose included), scored against the ground truth; region unseen.

BASELINES = ("copy-last", "pose-warp", "history-vote")


@pytest.fixture(scope="module")
def obs_data(tmp_path_factory, run_occwm):
    """2 val scenes x 17 frames with observed labels (observer view) and drifting believed poses;
    one/ holds the first val scene alone (for the costlier next-state checks)."""
    d = tmp_path_factory.mktemp("obs")
    run_occwm("synth", "--split", "tiny", "--seed", "4", "--frames", "17", "--threads", "1", "--quiet",
              "--observer", "view", "--odometry-drift", "--out", d / "data", timeout=300)
    (d / "one").mkdir()
    first = sorted((d / "data" / "val").glob("*.occseq"))[0]
    (d / "one" / first.name).symlink_to(first)
    return d


def obs_scenes(obs_data, where="data"):
    scenes = [read_scene(p) for p in split_files(obs_data / where, "val")]
    for s in scenes:  # the data do exercise the channel
        assert s.has_observation and not np.array_equal(s.observed, s.labels)
        assert not np.array_equal(s.observed_grid_to_world, s.grid_to_world)
    return scenes


@pytest.mark.parametrize("task,region,where", [("next", "whole", "one"), ("next", "unseen", "one"),
                                               ("autoregressive", "whole", "data"),
                                               ("autoregressive", "unseen", "data")])
def test_python_baselines_equal_cpp_with_observation(setup, obs_data, run_occwm_json, task, region, where):
    """occwm.evaluate --baseline-impl python (occwm.protocol: its baselines, what they are fed,
    the unseen mask) scores copy-last, pose-warp and history-vote exactly as `occwm eval`."""
    d, binary = setup
    obs_scenes(obs_data, where)
    data = obs_data / where
    res = evaluate.main(["--data", str(data), "--tokenizer", str(d / "tokenizer.pt"), "--world", str(d / "roboocc.pt"),
                         "--task", task, "--region", region, "--baseline-impl", "python",
                         "--occwm-bin", str(binary)])
    assert [m for m in res["methods"] if m in BASELINES] == list(BASELINES)
    for b in BASELINES:
        py = res["methods"][b]
        cpp = run_occwm_json("eval", "--baseline", b, "--task", task, "--data", data, "--region", region,
                             "--json", "--threads", "1")
        assert cpp["region"] == py["region"] == region
        assert_same_eval(py, cpp, task, b)
    # The models' rows are scored on the same voxels.
    assert res["methods"]["roboocc"]["voxels"] == res["methods"]["copy-last"]["voxels"]


def test_unseen_is_the_part_of_whole_no_history_frame_knows(obs_data):
    s = obs_scenes(obs_data)[0]
    unseen = protocol.scene_unseen_mask(s, range(6), 6)
    assert 0 < int(unseen.sum()) < unseen.size
    # A frame's own observation warped to itself (the identity): its known voxels are seen.
    own = protocol.scene_unseen_mask(s, [5], 5)
    assert np.array_equal(own == 0, s.observed[5] != 255)
    # More history, less unseen.
    assert protocol.scene_unseen_mask(s, range(12), 12).sum() < protocol.scene_unseen_mask(s, [11], 12).sum()


class Recorder(protocol.Forecaster):
    """Records what it is fed; forecasts the scene's ground truth (so a perfect score proves the
    scoring is against the ground truth, not the observation)."""

    name = "recorder"

    def __init__(self, scene):
        self.scene, self.log = scene, []

    def reset(self, dims, voxel_size):
        super().reset(dims, voxel_size)
        self.log.append(("reset", tuple(dims), voxel_size))

    def observe(self, labels, pose, predicted=False):
        self.log.append(("observe", np.array(labels), np.array(pose[0]), np.array(pose[1]), predicted))

    def forecast(self, pose):
        g2w = np.array(pose[1])
        pos = [i for i in range(len(self.scene)) if np.array_equal(self.scene.observed_grid_to_world[i], g2w)]
        assert len(pos) == 1, "forecast asked at a pose that is not a frame's believed pose"
        self.log.append(("forecast", pos[0], np.array(pose[0])))
        return self.scene.labels[pos[0]]


@pytest.mark.parametrize("spec", [protocol.NEXT, protocol.AUTOREGRESSIVE], ids=["next", "autoregressive"])
def test_protocol_feeds_the_observation_channel(obs_data, spec):
    s = obs_scenes(obs_data)[0]
    rec = Recorder(s)
    res = protocol.evaluate_window(rec, s, 0, spec, ("whole",))
    pooled = metrics.Confusion()
    for c in res["whole"]:
        pooled.merge(c)
    assert metrics.score(pooled).iou == 1.0 and metrics.score(pooled).miou == 1.0
    assert rec.log[0] == ("reset", s.labels.shape[1:], s.voxel_size)
    observed = [e for e in rec.log if e[0] == "observe"]
    forecasts = [e for e in rec.log if e[0] == "forecast"]
    assert [e[1] for e in forecasts] == list(range(spec.history, spec.frames_needed))
    for e in forecasts:
        assert np.array_equal(e[2], s.observed_cam_to_world[e[1]])
    for i, e in enumerate(observed):
        predicted = spec.feedback and i >= spec.history
        assert e[4] == predicted
        labels = s.labels[i] if predicted else s.observed[i]  # a fed-back forecast, or the observation
        assert np.array_equal(e[1], labels), i
        assert np.array_equal(e[2], s.observed_cam_to_world[i]) and np.array_equal(e[3], s.observed_grid_to_world[i])
    assert len(observed) == spec.frames_needed - 1


class RecordingWorld(torch.nn.Module):
    """A world model wrapper recording the pose conditions it is given."""

    def __init__(self, w):
        super().__init__()
        self.w, self.poses = w, []

    def forward(self, tokens, poses):
        self.poses.append(poses[0].clone())
        return self.w(tokens, poses)

    def init_state(self, *a, **k):
        return self.w.init_state(*a, **k)

    def step(self, state, tokens, pose):
        self.poses.append(pose.clone())
        return self.w.step(state, tokens, pose)


def test_pytorch_protocols_feed_the_observation_channel(setup, obs_data, monkeypatch):
    d, _ = setup
    s = obs_scenes(obs_data)[0]
    tok, _ = evaluate.load_tokenizer(d / "tokenizer.pt", "cpu")
    world, _ = evaluate.load_world(d / "roboocc.pt", "cpu")
    fed = []
    real = evaluate.tokenize
    monkeypatch.setattr(evaluate, "tokenize", lambda t, labels, device, batch=16: (
        fed.append(np.array(labels)), real(t, labels, device, batch))[1])
    units = evaluate.make_units([s], evaluate.NEXT_FRAMES, False, 16)
    rw = RecordingWorld(world)
    conf = evaluate.eval_next(tok, {"m": rw}, units, "unseen", "cpu")
    assert np.array_equal(fed[0], s.observed[:17])  # the model's inputs
    assert np.array_equal(fed[1], s.labels[1:17])  # 'recon': the ground truth of the targets
    assert torch.equal(rw.poses[0], s.observed_poses()[:16]) and not torch.equal(rw.poses[0], s.poses()[:16])
    # Scored on the unseen voxels, against the ground truth.
    want = sum(int(((s.labels[t] != 255) & (protocol.scene_unseen_mask(s, range(t), t) != 0)).sum())
               for t in range(1, 17))
    assert conf["m"].total() == conf["recon"].total() == want
    fed.clear()
    rw.poses.clear()
    units = evaluate.make_units([s], evaluate.AR_CONTEXT + evaluate.AR_STEPS, False, 12)
    confs = evaluate.eval_autoregressive(tok, {"m": rw}, units, "unseen", "cpu")
    assert len(fed) == 1 and np.array_equal(fed[0], s.observed[:6])
    assert len(rw.poses) == 11
    for i, p in enumerate(rw.poses):
        assert torch.equal(p[0], s.observed_poses()[i]), i
    for k, c in enumerate(confs["m"]):  # the rollout's history: the 6 context frames only
        m = protocol.scene_unseen_mask(s, range(6), 6 + k)
        assert c.total() == int(((s.labels[6 + k] != 255) & (m != 0)).sum()), k


class FakeRuntime:
    """Stands in for occwm.runtime: sessions record what they are fed, forecast empty."""

    def __init__(self):
        self.log = []
        rt = self

        class Session:
            def __init__(self, model, threads=1, max_rollout=1):
                self.model = model

            def observe(self, labels, pose):
                rt.log.append(("observe", np.array(labels), np.array(pose[0]), np.array(pose[1])))

            def predict(self, pose):
                rt.log.append(("predict", np.array(pose[0]), np.array(pose[1])))
                return np.zeros(self.model.grid, dtype=np.uint8)

            def rollout(self, poses):
                rt.log.append(("rollout", [np.array(p[1]) for p in poses]))
                return [np.zeros(self.model.grid, dtype=np.uint8) for _ in poses]

            def encode(self, labels):
                rt.log.append(("encode", np.array(labels)))
                return labels

            def decode(self, codes):
                return codes

        self.Session = Session


class FakeModel:
    grid = (60, 60, 36)


def test_runtime_protocols_feed_the_observation_channel(obs_data):
    from occwm import evaluate_runtime as er

    s = obs_scenes(obs_data)[0]
    rt = FakeRuntime()
    units = evaluate.make_units([s], evaluate.NEXT_FRAMES, False, 16)
    conf = er.eval_next(rt, {"m": FakeModel()}, units, evaluate.region_mask, "whole", 1, lambda m: None)
    obs = [e for e in rt.log if e[0] == "observe"]
    pred = [e for e in rt.log if e[0] == "predict"]
    enc = [e for e in rt.log if e[0] == "encode"]
    assert len(obs) == len(pred) == len(enc) == 16
    for t in range(16):
        assert np.array_equal(obs[t][1], s.observed[t])
        assert np.array_equal(obs[t][3], s.observed_grid_to_world[t])
        assert np.array_equal(pred[t][1], s.observed_cam_to_world[t + 1])
        assert np.array_equal(pred[t][2], s.observed_grid_to_world[t + 1])
        assert np.array_equal(enc[t][1], s.labels[t + 1])  # 'recon' of the ground truth
    assert metrics.score(conf["recon"]).iou == 1.0  # scored against the ground truth
    rt.log.clear()
    units = evaluate.make_units([s], evaluate.AR_CONTEXT + evaluate.AR_STEPS, False, 12)
    confs = er.eval_autoregressive(rt, {"m": FakeModel()}, units, evaluate.region_mask, "unseen", 1,
                                   lambda m: None)
    obs = [e for e in rt.log if e[0] == "observe"]
    (roll,) = [e for e in rt.log if e[0] == "rollout"]
    assert len(obs) == 6 and all(np.array_equal(o[1], s.observed[t]) for t, o in enumerate(obs))
    assert all(np.array_equal(g, s.observed_grid_to_world[6 + k]) for k, g in enumerate(roll[1]))
    for k, c in enumerate(confs["m"]):
        m = protocol.scene_unseen_mask(s, range(6), 6 + k)
        assert c.total() == int(((s.labels[6 + k] != 255) & (m != 0)).sum()), k


def test_files_without_observation_are_fed_the_ground_truth(setup):
    d, _ = setup
    s = read_scene(split_files(d / "data", "val")[0])
    assert not s.has_observation
    assert s.observed is s.labels and s.observed_grid_to_world is s.grid_to_world
    assert torch.equal(s.observed_poses(), s.poses())
    with pytest.raises(SystemExit):  # unseen needs a forecasting protocol's history
        evaluate.main(["--data", str(d / "data"), "--tokenizer", str(d / "tokenizer.pt"), "--task", "recon",
                       "--region", "unseen"])
