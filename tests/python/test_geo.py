"""The geometry-grounded variant roboocc-geo (occwm.model.geo): reference properties, export,
and the C++ runtime agreeing with the reference end to end (issue: geometry-grounded model).

- the untrained head (zero output layer) forecasts exactly pose-warp;
- the reference warp reproduces the C++ pose-warp baseline's scores exactly;
- a head with random non-zero weights, exported on top of the shipped default model's
  tokenizer and world model and converted by `occwm convert`, scores the same in the runtime
  (`occwm eval --model`) as in the reference on both protocols (within 0.01 points);
- the same for format 1.2 heads (a history of frames, the soft prior, the head on unknown voxels
  only); an untrained history head forecasts the vote of its frames;
- configs round-trip and the paper variants' configs are unchanged (no geo_head key).
"""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

from occwm.export import load_export_geo
from occwm.model.config import GeoHeadConfig, ModelConfig, get_config
from occwm.model.geo import GeoHead, fuse_history, pose_warp_classes, source_coords, warp_features
from occwm.train.train_geo import NEXT_FRAMES, Frames, model_file, validate

REPO = Path(os.environ.get("OCCWM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BASE_EXPORT = REPO / "models" / "roboocc-small"


@pytest.fixture(scope="module")
def data(tmp_path_factory, occwm_bin):
    out = tmp_path_factory.mktemp("geo")
    subprocess.run([str(occwm_bin), "synth", "--split", "tiny", "--seed", "12", "--frames", "20",
                    "--out", str(out), "--quiet", "--threads", "1"], check=True)
    return out


def export_geo(pt, export) -> None:
    """occwm.export --from-export: the shipped paper model's tokenizer and world model + the head."""
    subprocess.run(["/usr/bin/python3", "-m", "occwm.export", "--from-export", str(BASE_EXPORT),
                    "--geo", str(pt), "--out", str(export)], check=True, cwd=REPO,
                   env=dict(os.environ, PYTHONPATH=str(REPO / "tools" / "python")))


HISTORY_HEADS = {  # format 1.2 heads: the shipped default's kind, and a soft prior on all voxels
    "history-unknown": dict(history=4, prior="soft", empty_scale=0.8, head_region="unknown",
                            rollout_feedback=False),
    "history-all": dict(history=3, prior="soft", empty_scale=0.9, rollout_feedback=False),
}


def random_head(seed=3, **cfg) -> GeoHead:
    torch.manual_seed(seed)
    head = GeoHead(GeoHeadConfig(hidden=16, dilations=(1, 2), **cfg))
    with torch.no_grad():  # a head that changes the forecast (the trained one's scale)
        head.proj_out.weight.normal_(0.0, 1.0)
        head.proj_out.bias.normal_(0.0, 0.5)
        head.prior_scale.fill_(1.5)
    return head.eval()


def test_untrained_head_is_pose_warp(data):
    frames = Frames(data, "val", 0, NEXT_FRAMES)
    head = GeoHead(GeoHeadConfig()).eval()
    q = source_coords(frames.g2w[0, 3], frames.g2w[0, 4], frames.dims, frames.voxel)
    code, soft, off = warp_features(frames.labels[0, 3], q)
    with torch.no_grad():
        out = head(code[None], soft[None], off[None]).argmax(1)[0]
    assert torch.equal(out, pose_warp_classes(code))
    assert torch.allclose(soft.sum(0), torch.ones(()), atol=1e-6)
    assert float(off.abs().max()) <= 0.5


def test_reference_warp_scores_like_the_cpp_pose_warp(data, occwm_bin):
    v = validate(GeoHead(GeoHeadConfig()).eval(), Frames(data, "val", 0, NEXT_FRAMES))
    for task, key in [("next", "val_next_pw"), ("autoregressive", "val_ar_pw")]:
        r = subprocess.run([str(occwm_bin), "eval", "--baseline", "pose-warp", "--task", task,
                            "--data", str(data), "--json"], check=True, capture_output=True, text=True)
        cpp = json.loads(r.stdout)
        cpp = cpp["results"][0] if "results" in cpp else cpp
        assert cpp["iou"] == pytest.approx(v[key + "_iou"], abs=1e-9)
        assert cpp["miou"] == pytest.approx(v[key + "_miou"], abs=1e-9)


def test_validation_is_fed_the_observation_channel(tmp_path, occwm_bin):
    """On files with observed labels and drifting believed poses, validation feeds what
    `occwm eval` feeds (the observation at the believed poses) and scores against the ground
    truth: the reference pose-warp scores as the C++ baseline does."""
    data = tmp_path / "obs"
    subprocess.run([str(occwm_bin), "synth", "--split", "tiny", "--seed", "12", "--frames", "17",
                    "--observer", "view", "--odometry-drift", "--out", str(data), "--quiet",
                    "--threads", "1"], check=True)
    frames = Frames(data, "val", 0, NEXT_FRAMES)
    assert frames.observed is not frames.labels and frames.obs_g2w is not frames.g2w
    v = validate(GeoHead(GeoHeadConfig(hidden=8, dilations=(1,))).eval(), frames)
    for task, key in [("next", "val_next_pw"), ("autoregressive", "val_ar_pw")]:
        r = subprocess.run([str(occwm_bin), "eval", "--baseline", "pose-warp", "--task", task,
                            "--data", str(data), "--json"], check=True, capture_output=True, text=True)
        cpp = json.loads(r.stdout)
        assert cpp["iou"] == pytest.approx(v[key + "_iou"], abs=1e-9), task
        assert cpp["miou"] == pytest.approx(v[key + "_miou"], abs=1e-9), task
    # An untrained head is pose-warp: fed the same, it scores the same.
    assert v["val_next_iou"] == pytest.approx(v["val_next_pw_iou"], abs=1e-9)


@pytest.mark.parametrize("kind", ["1.1", *HISTORY_HEADS])
def test_runtime_agrees_with_the_reference(data, tmp_path, occwm_bin, kind):
    head = random_head(**HISTORY_HEADS.get(kind, {}))
    pt = tmp_path / "geo.pt"
    torch.save(model_file(head, 0, {}), pt)
    export = tmp_path / "export"
    export_geo(pt, export)
    back = load_export_geo(export)
    for k, t in head.state_dict().items():
        assert torch.equal(back.state_dict()[k], t), k
    model = tmp_path / "geo.occwm"
    subprocess.run([str(occwm_bin), "convert", str(export), "-o", str(model)], check=True,
                   capture_output=True)
    info = json.loads(subprocess.run([str(occwm_bin), "inspect", str(model), "--json"], check=True,
                                     capture_output=True, text=True).stdout)
    assert info["format_version"] == ("1.1" if kind == "1.1" else "1.2")
    assert info["variant"] == "roboocc-geo"
    v = validate(head, Frames(data, "val", 0, NEXT_FRAMES))
    assert abs(v["val_next_iou"] - v["val_next_pw_iou"]) > 0.05  # the head does change things
    for task, key in [("next", "val_next"), ("autoregressive", "val_ar")]:
        r = subprocess.run([str(occwm_bin), "eval", "--model", str(model), "--task", task,
                            "--data", str(data), "--json"], check=True, capture_output=True, text=True)
        cpp = json.loads(r.stdout)
        assert cpp["iou"] == pytest.approx(v[key + "_iou"], abs=0.01), task
        assert cpp["miou"] == pytest.approx(v[key + "_miou"], abs=0.01), task


def test_an_untrained_history_head_is_the_vote_of_its_frames(data):
    """Zero output layer, soft prior: the forecast is the argmax of the mean trilinear histogram
    of the history (empty share scaled), empty where no frame knows the voxel."""
    frames = Frames(data, "val", 0, NEXT_FRAMES)
    head = GeoHead(GeoHeadConfig(**HISTORY_HEADS["history-unknown"])).eval()
    feats = [frames.warp(frames.labels[0, t], 0, t, 6) for t in (5, 4, 3, 2)]
    code, soft, off = fuse_history(feats)
    mean = sum(f[1].double() for f in feats) / 4
    assert torch.equal(soft, mean.float())
    assert torch.equal(code, feats[0][0])
    vote = soft[:12].clone()
    vote[0] *= 0.8
    with torch.no_grad():
        out = head(code[None], soft[None], off[None]).argmax(1)[0]
    assert torch.equal(out, vote.argmax(0))
    assert bool((soft[:12].sum(0) == 0).any())  # some voxels have no known source: empty there
    assert bool((out[soft[:12].sum(0) == 0] == 0).all())


def test_history_head_configs_are_checked():
    with pytest.raises(ValueError, match="rollout_feedback needs history 1"):
        GeoHeadConfig(history=4)
    with pytest.raises(ValueError, match="soft prior only"):
        GeoHeadConfig(empty_scale=0.5)
    with pytest.raises(ValueError):
        GeoHeadConfig(history=0)
    with pytest.raises(ValueError):
        GeoHeadConfig(head_region="some")


def test_configs_round_trip_and_paper_variants_unchanged():
    cfg = get_config("small")
    assert "geo_head" not in cfg.to_dict() and cfg.variant == "roboocc"
    geo = ModelConfig(cfg.name, cfg.tokenizer, cfg.world_model, GeoHeadConfig(dilations=(1, 2, 4)))
    assert geo.variant == "roboocc-geo"
    back = ModelConfig.from_dict(json.loads(json.dumps(geo.to_dict())))
    assert back == geo
    with pytest.raises(ValueError):
        GeoHeadConfig(block="sparse")


def test_converter_refuses_a_head_the_runtime_cannot_run(tmp_path, occwm_bin):
    head = GeoHead(GeoHeadConfig(block="dense", dilations=(1,))).eval()
    pt = tmp_path / "dense.pt"
    torch.save(model_file(head, 0, {}), pt)
    export = tmp_path / "export"
    export_geo(pt, export)
    out = tmp_path / "dense.occwm"
    r = subprocess.run([str(occwm_bin), "convert", str(export), "-o", str(out)], capture_output=True,
                       text=True)
    assert r.returncode == 1, r.stderr
    assert "block 'dense' is not supported by the runtime" in r.stderr
    assert not out.exists()
