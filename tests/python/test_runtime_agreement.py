"""The C++ runtime and the PyTorch reference score the shipped default model alike.

`occwm eval --model models/roboocc-small.occwm` (the runtime, streaming) and the reference's own
evaluation (`occwm.evaluate`, full-window forward, on the export `models/roboocc-small/` of the
same weights) must agree within 0.1 IoU / mIoU points on both protocols (issue: default model),
on a short synthetic split generated here.
"""
import json
import os
import subprocess
from pathlib import Path

import pytest
import torch

from occwm import evaluate as ev
from occwm.export import load_export
from occwm.train.data import read_scene

REPO = Path(os.environ.get("OCCWM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
MODEL = REPO / "models" / "roboocc-small.occwm"
EXPORT = REPO / "models" / "roboocc-small"
TOL = 0.1  # points


def occwm_bin() -> str:
    b = os.environ.get("OCCWM_BIN", str(REPO / "build" / "tools" / "cli" / "occwm"))
    assert Path(b).exists(), f"{b}: build the CLI first"
    return b


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    out = tmp_path_factory.mktemp("agree")
    subprocess.run([occwm_bin(), "synth", "--split", "tiny", "--seed", "11", "--frames", "20",
                    "--out", str(out), "--quiet", "--threads", "1"], check=True)
    return out


@pytest.fixture(scope="module")
def reference():
    torch.set_num_threads(1)
    tok, world, _ = load_export(EXPORT)
    return tok.eval(), world.eval()


def runtime_eval(data: Path, task: str) -> dict:
    r = subprocess.run([occwm_bin(), "eval", "--model", str(MODEL), "--task", task, "--data", str(data),
                        "--json", "--threads", "1"], check=True, capture_output=True, text=True)
    return json.loads(r.stdout)


def scenes(data: Path):
    return [read_scene(p) for p in sorted((data / "val").glob("*.occseq"))]


def assert_close(rt: dict, py: dict):
    assert abs(rt["iou"] - py["iou"]) <= TOL, (rt["iou"], py["iou"])
    assert abs(rt["miou"] - py["miou"]) <= TOL, (rt["miou"], py["miou"])
    for name, v in py["per_class_iou"].items():
        w = rt["per_class_iou"][name]
        assert (v is None) == (w is None), name
        if v is not None:
            assert abs(v - w) <= 0.5, (name, v, w)  # per class: fewer voxels, looser


def test_shipped_model_files_exist():
    assert MODEL.is_file() and (EXPORT / "model.json").is_file()


@torch.no_grad()
def test_next_state_agrees(data, reference):
    tok, world = reference
    units = ev.make_units(scenes(data), ev.NEXT_FRAMES, False, 16)
    conf = ev.eval_next(tok, {"m": world}, units, "whole", torch.device("cpu"))["m"]
    py = ev.next_result(conf, "next", "m", "whole", len(units), len(units) * 16)
    rt = runtime_eval(data, "next")
    assert rt["frames_evaluated"] == py["frames_evaluated"]
    assert_close(rt, py)


@torch.no_grad()
def test_autoregressive_agrees(data, reference):
    tok, world = reference
    units = ev.make_units(scenes(data), ev.AR_CONTEXT + ev.AR_STEPS, False, 12)
    confs = ev.eval_autoregressive(tok, {"m": world}, units, "whole", torch.device("cpu"))["m"]
    py = ev.ar_result(confs, "m", "whole", len(units))
    rt = runtime_eval(data, "autoregressive")
    assert_close(rt, py)
    for a, b in zip(rt["steps"], py["steps"]):
        assert abs(a["iou"] - b["iou"]) <= TOL and abs(a["miou"] - b["miou"]) <= TOL
