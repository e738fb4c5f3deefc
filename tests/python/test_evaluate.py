"""occwm.evaluate on tiny data: JSON keys, sane values, tables, and the C++ tool agreeing.

The models are tiny random-init ones (the numbers are meaningless; the plumbing is what is
checked): the learned rows must be scored exactly as `occwm eval --pred` scores the same
forecast files, and the baseline rows must be the C++ baselines on the same frames.
"""
import json
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm import evaluate  # noqa: E402
from occwm.classes import SEMANTIC_NAMES  # noqa: E402
from occwm.model import OccTokenizer, RoboOccWorld  # noqa: E402
from occwm.train.common import model_config, model_file_payload  # noqa: E402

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
    assert list(res["methods"]) == ["recon", "copy-last", "pose-warp", "roboocc"]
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
    assert list(res["methods"]) == ["copy-last", "pose-warp", "roboocc", "baseline"]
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
    res = run(setup, "--task", "next", "--world", d / "roboocc.pt", "--sliding", "--stride", "3")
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
