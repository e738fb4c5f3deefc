"""The C++ runtime runs the aligned world model (variant roboocc-aligned, model format 1.3, 1.4
with the residual gate) as the reference does: a model of random weights (prior over the known
mass, fusion MLP with two voxel-context blocks; and one with the residual gate), exported,
converted and scored by `occwm eval --model` must give the reference's exact streaming scores
(occwm.train.eval_aligned.exact_scores) on both protocols, on a 12-class track (the model's
person class left out of the argmax) and on the people track (13 classes).
"""
import json
import os
import subprocess
from pathlib import Path

import pytest
import torch

from occwm.export_aligned import export
from occwm.model.aligned import AlignedConfig, AlignedWorld
from occwm.model.config import WorldModelConfig
from occwm.train.eval_aligned import exact_scores

REPO = Path(os.environ.get("OCCWM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
TOL = 0.1  # points: the runtime == reference bar (seen: equal to 0.01)


def occwm_bin() -> str:
    b = os.environ.get("OCCWM_BIN", str(REPO / "build" / "tools" / "cli" / "occwm"))
    assert Path(b).exists(), f"{b}: build the CLI first"
    return b


def random_model(tmp_path_factory, name: str, **aligned):
    out = tmp_path_factory.mktemp(name)
    torch.manual_seed(3)
    wcfg = WorldModelConfig(dim=16, enc_layers=1, mid_blocks=1, dec_layers=1, num_heads=2,
                            ffn_dim=32, pose_hidden=16, mid_groups=4)
    m = AlignedWorld(wcfg, AlignedConfig(fusion_hidden=8, prior_known=True, **aligned)).eval()
    with torch.no_grad():  # a world model whose output changes labels, not the zero-init head
        m.unpool.weight.normal_(0.0, 0.5)
        m.unpool.bias.normal_(0.0, 0.5)
        m.fuse_out.weight.normal_(0.0, 0.3)
        m.fuse_out.bias.normal_(0.0, 0.1)
        for pt in m.fuse_points:  # zero-initialised: the blocks would be the identity
            pt.weight.normal_(0.0, 0.3)
            pt.bias.normal_(0.0, 0.1)
    export(m, out / "export", name)
    path = out / f"{name}.occwm"
    subprocess.run([occwm_bin(), "convert", str(out / "export"), "-o", str(path)], check=True,
                   capture_output=True)
    return m, path


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    return random_model(tmp_path_factory, "aligned-test", fusion_dilations=(1, 2))


@pytest.fixture(scope="module")
def gated_file(tmp_path_factory):
    return random_model(tmp_path_factory, "aligned-gated", gate_power=2.0)


def synth(tmp_path_factory, track: str) -> Path:
    out = tmp_path_factory.mktemp(track)
    subprocess.run([occwm_bin(), "synth", "--track", track, "--seed", "11", "--frames", "20",
                    "--only", "val", "--out", str(out), "--quiet", "--threads", "1"], check=True)
    return out


def runtime_scores(path: Path, data: Path, task: str) -> dict:
    r = subprocess.run([occwm_bin(), "eval", "--model", str(path), "--task", task, "--data",
                        str(data), "--json", "--threads", "1"], check=True, capture_output=True,
                       text=True)
    return json.loads(r.stdout)


@pytest.mark.parametrize("track", ["tiny-view", "tiny-people"])
def test_runtime_equals_the_reference(model_file, tmp_path_factory, track):
    model, path = model_file
    data = synth(tmp_path_factory, track)
    torch.set_num_threads(1)
    ref = exact_scores(model, data / "val", 0)
    for task, key in (("next", "next"), ("autoregressive", "ar")):
        rt = runtime_scores(path, data, task)
        got = rt["pooled"] if task == "autoregressive" else rt  # the reference pools the steps
        assert abs(got["iou"] - ref[f"{key}_iou"]) <= TOL, (task, got["iou"], ref[f"{key}_iou"])
        assert abs(got["miou"] - ref[f"{key}_miou"]) <= TOL, (task, got["miou"], ref[f"{key}_miou"])


def test_gated_runtime_equals_the_reference(gated_file, tmp_path_factory):
    model, path = gated_file
    info = json.loads(subprocess.run([occwm_bin(), "inspect", str(path), "--json"], check=True,
                                     capture_output=True, text=True).stdout)
    assert info["format_version"] == "1.4", info["format_version"]
    data = synth(tmp_path_factory, "tiny-view")
    torch.set_num_threads(1)
    ref = exact_scores(model, data / "val", 0)
    for task, key in (("next", "next"), ("autoregressive", "ar")):
        rt = runtime_scores(path, data, task)
        got = rt["pooled"] if task == "autoregressive" else rt
        assert abs(got["iou"] - ref[f"{key}_iou"]) <= TOL, (task, got["iou"], ref[f"{key}_iou"])
        assert abs(got["miou"] - ref[f"{key}_miou"]) <= TOL, (task, got["miou"], ref[f"{key}_miou"])
