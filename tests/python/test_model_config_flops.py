"""Presets, variants, config round trip, parameter and FLOP counting."""
import json
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm.model import PRESETS, VARIANTS, ModelConfig, RoboOccWorld, get_config  # noqa: E402
from occwm.model.flops import MacCounter, count_params, report, world_model_macs_per_frame  # noqa: E402
from occwm.model.hsta import CausalConv3d  # noqa: E402

torch.set_num_threads(1)


def test_paper_preset_follows_the_paper():
    cfg = get_config("paper")
    w, t = cfg.world_model, cfg.tokenizer
    assert (w.enc_layers, w.mid_blocks, w.dec_layers) == (6, 2, 6)
    assert (t.codebook_size, t.code_dim) == (512, 64) and w.dim == 64
    assert w.long_kernel == (7, 1, 1) and w.short_kernels == ((3, 7, 7), (3, 3, 3))
    assert t.grid == (60, 60, 36)


@pytest.mark.parametrize("preset", list(PRESETS))
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_config_round_trip(preset, variant):
    cfg = get_config(preset, variant)
    again = ModelConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg


def test_bad_config_rejected():
    with pytest.raises(ValueError):
        get_config("small", "no-such-variant")
    with pytest.raises(ValueError):
        get_config("huge")


def test_conv_macs_are_analytic():
    conv = CausalConv3d(4, 6, (3, 5, 5))
    counter = MacCounter(conv)
    conv(torch.zeros(1, 4, 1, 7, 8))
    counter.close()
    assert counter.macs == 6 * 7 * 8 * 4 * 3 * 5 * 5


def test_world_model_flops_per_frame_small():
    model = RoboOccWorld(get_config("small").world_model)
    cfg = model.cfg
    hw, c = 30 * 30, cfg.dim
    macs = world_model_macs_per_frame(model)
    # Hand count of the small preset (k = kernel volume, per BEV cell).
    hsta = c * c * (7 + 7 + 147 + 27) + 2 * c * c
    ccsa = 4 * c * c + 2 * c * cfg.ffn_dim + 2 * cfg.attn_window * c
    pose = (cfg.pose_dim * cfg.pose_hidden + cfg.pose_hidden ** 2 + cfg.pose_hidden * 6 * c) / hw
    mid = cfg.mid_blocks * 2 * 9 * c * c
    layers = cfg.enc_layers + cfg.dec_layers
    expected = hw * (cfg.code_dim * c + layers * (hsta + ccsa + pose) + mid + c * cfg.codebook_size)
    assert macs == pytest.approx(expected, rel=1e-9)


def test_report_covers_everything():
    rows = report()
    assert len(rows) == len(PRESETS) * (1 + len(VARIANTS))
    by = {(r["preset"], r["part"]): r for r in rows}
    for p in PRESETS:
        assert by[(p, "world_model[roboocc]")]["gflops_frame"] > by[(p, "world_model[ccsa-only]")]["gflops_frame"]
        assert by[(p, "tokenizer")]["gflops_encode"] > 0
    assert by[("paper", "world_model[roboocc]")]["params"] == count_params(RoboOccWorld(get_config("paper").world_model))
