"""`occwm eval --sliding` (C++) against the reference `occwm.evaluate --sliding`.

On a small synthetic split (2 val scenes x 20 frames) with a short stride, so each scene has
several windows. The reference cuts the windows itself (make_units), writes each as its own
.occseq, scores copy-last / pose-warp by running the C++ tool on those files, and runs its PyTorch
world model on them; `occwm eval --sliding` cuts the same windows in C++ and runs the baselines
and the runtime (models/roboocc-small.occwm; the reference loads the same weights from their
export models/roboocc-small/). Baselines: the same counts, so identical scores; the model: within
TOL IoU / mIoU points (the runtime streams, the reference's next-state task is one full-window
forward pass).
"""
import json
import os
from pathlib import Path

import pytest
import torch

from occwm import evaluate as ev
from occwm.export import load_export
from occwm.train.common import model_file_payload

REPO = Path(os.environ.get("OCCWM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
MODEL = REPO / "models" / "roboocc-small.occwm"
EXPORT = REPO / "models" / "roboocc-small"
TOL = 0.01  # points
BASELINES = ("copy-last", "pose-warp")


@pytest.fixture(scope="module")
def setup(tmp_path_factory, run_occwm, occwm_bin):
    """Synthetic data and the shipped model's weights as the reference's model files."""
    torch.set_num_threads(1)
    d = tmp_path_factory.mktemp("sliding")
    run_occwm("synth", "--split", "tiny", "--seed", "11", "--frames", "20", "--threads", "1", "--quiet",
              "--out", d / "data", timeout=300)
    tok, world, mcfg = load_export(EXPORT)
    tmf = model_file_payload("tokenizer", tok, mcfg, 0, {})
    torch.save(tmf, d / "tokenizer.pt")
    torch.save(model_file_payload("world_model", world, mcfg, 0, {"tokenizer_hash": tmf["hash"]}), d / "world.pt")
    return d, occwm_bin


def reference(setup, task, stride) -> dict:
    d, binary = setup
    out = d / f"ref-{task}.json"
    ev.main(["--data", str(d / "data"), "--tokenizer", str(d / "tokenizer.pt"), "--world", f"m={d / 'world.pt'}",
             "--task", task, "--sliding", "--stride", str(stride), "--occwm-bin", str(binary),
             "--baselines", ",".join(BASELINES),
             "--threads", "1", "--json", str(out)])
    return json.loads(out.read_text())


def runtime(setup, run_occwm_json, task, stride) -> dict:
    d, _ = setup
    j = run_occwm_json("eval", "--model", MODEL, "--baseline", BASELINES[0], "--baseline", BASELINES[1],
                       "--task", task, "--sliding", "--stride", stride, "--data", d / "data", "--json",
                       "--threads", "1")
    return {r["method"] if r["method"] in BASELINES else "m": r for r in j["results"]}


def compare(ref: dict, cpp: dict, windows: int, stride: int):
    assert ref["sliding"] and ref["windows"] == windows and ref["window_stride"] == stride
    for name in ("m", *BASELINES):
        r, c = ref["methods"][name], cpp[name]
        assert c["sliding"] is True and c["windows"] == windows and c["window_stride"] == stride, name
        assert c["scenes"] == 2, name  # scenes stay scenes; the reference counts windows
        assert c["frames_evaluated"] == r["frames_evaluated"], name
        assert abs(c["iou"] - r["iou"]) <= TOL, (name, c["iou"], r["iou"])
        assert abs(c["miou"] - r["miou"]) <= TOL, (name, c["miou"], r["miou"])
        if name in BASELINES:  # the same windows, the same C++ baseline: the same counts
            for k in ("iou", "miou", "per_class_iou", "voxels"):
                assert c[k] == r[k], (name, k)


def test_next_sliding_agrees(setup, run_occwm_json):
    # 20 frames, 17-frame windows every 3: starts 0 and 3 in each of the 2 scenes
    compare(reference(setup, "next", 3), runtime(setup, run_occwm_json, "next", 3), windows=4, stride=3)


def test_autoregressive_sliding_agrees(setup, run_occwm_json):
    # 20 frames, 12-frame windows every 8: starts 0 and 8 in each of the 2 scenes
    ref = reference(setup, "autoregressive", 8)
    cpp = runtime(setup, run_occwm_json, "autoregressive", 8)
    compare(ref, cpp, windows=4, stride=8)
    for name in ("m", *BASELINES):
        for a, b in zip(cpp[name]["steps"], ref["methods"][name]["steps"]):
            assert abs(a["iou"] - b["iou"]) <= TOL and abs(a["miou"] - b["miou"]) <= TOL, (name, a["step"])


def test_default_stride_matches_the_reference(setup, run_occwm_json):
    # stride 0 = the task's default (next 16, autoregressive 12): one window per 20-frame scene
    d, _ = setup
    for task, stride in (("next", 16), ("autoregressive", 12)):
        j = run_occwm_json("eval", "--baseline", "pose-warp", "--task", task, "--sliding", "--data", d / "data",
                           "--json", "--threads", "1")
        assert j["window_stride"] == stride and j["windows"] == 2 and j["scenes"] == 2, task
        units = ev.make_units([ev.read_scene(p) for p in sorted((d / "data" / "val").glob("*.occseq"))],
                              ev.NEXT_FRAMES if task == "next" else ev.AR_CONTEXT + ev.AR_STEPS, True, stride)
        assert len(units) == j["windows"], task


def test_cli_refusals(setup, run_occwm):
    d, _ = setup
    data = d / "data"
    cases = [
        (["--baseline", "copy-last", "--task", "next", "--stride", "3"], "--stride needs --sliding"),
        (["--baseline", "copy-last", "--task", "next", "--sliding", "--stride", "-1"], "--stride must be >= 0"),
        (["--pred", data / "val", "--sliding"], "not to --pred"),
    ]
    for args, message in cases:
        r = run_occwm("eval", *args, "--data", data, check=False)
        assert r.returncode != 0 and r.stdout == "", args
        assert r.stderr.startswith("occwm: error: ") and message in r.stderr, (args, r.stderr)
