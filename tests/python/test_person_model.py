"""The person class end to end (issue 23): a model with 13 classes (the standard table + person)
is exported, converted, inspected and run by the runtime on 13-class data; a 12-class model
refuses that data with a message naming both class tables."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from occwm import classes as occ_classes  # noqa: E402
from occwm import sequence as occseq  # noqa: E402
from occwm.export import export  # noqa: E402
from occwm.golden import golden_weights  # noqa: E402
from occwm.model.config import ModelConfig, TokenizerConfig, WorldModelConfig  # noqa: E402
from occwm.model.tokenizer import OccTokenizer  # noqa: E402
from occwm.model.world_model import RoboOccWorld  # noqa: E402

GRID = (4, 4, 2)


def tiny_model(out, num_classes: int):
    cfg = ModelConfig("tiny", TokenizerConfig(grid=GRID, class_embed_dim=1, decoder_voxel_dim=1,
                                              channels=(4, 4), num_res_blocks=1, num_groups=2,
                                              codebook_size=8, code_dim=4, num_classes=num_classes),
                      WorldModelConfig(variant="roboocc", codebook_size=8, code_dim=4, dim=4,
                                       enc_layers=1, mid_blocks=1, dec_layers=1, num_heads=2,
                                       ffn_dim=4, pose_hidden=4, mid_groups=2, attn_window=4))
    tok = OccTokenizer(cfg.tokenizer)
    golden_weights(tok)
    world = RoboOccWorld(cfg.world_model)
    golden_weights(world, codebook=tok.codebook.embedding.weight.detach().clone())
    export(tok.eval(), world.eval(), cfg, out, {"generator": "tests/python/test_person_model.py"})
    return out


def person_sequence(path, frames: int = 20):
    rng = np.random.default_rng(3)
    grid = occseq.GridSpec(dims=GRID, voxel_size=0.08)
    table = [occseq.ClassInfo(c.id, c.name, tuple(c.rgb))
             for c in (*occ_classes.CLASS_TABLE, occ_classes.PERSON_CLASS)]
    fr = []
    for t in range(frames):
        labels = rng.integers(0, 13, size=GRID).astype(np.uint8)
        labels[0, 0, 0] = occ_classes.PERSON
        g2w = np.eye(4, dtype=np.float32)
        g2w[0, 3] = 0.08 * (t % 2)
        fr.append(occseq.Frame(index=t, labels=labels, grid_to_world=g2w))
    seq = occseq.Sequence(scene_id="people", split="val", source="test", grid=grid, classes=table,
                          frames=fr)
    occseq.write_sequence(path, seq)
    return path


def test_a_13_class_model_converts_loads_and_forecasts_person(tmp_path, run_occwm):
    exp = tiny_model(tmp_path / "export13", 13)
    model = tmp_path / "tiny13.occwm"
    run_occwm("convert", str(exp), "-o", str(model))
    info = json.loads(run_occwm("inspect", str(model), "--json").stdout)
    names = [c["name"] for c in info["classes"]]
    assert len(names) == 13 and names[-1] == "person"
    data = person_sequence(tmp_path / "people.occseq")
    r = json.loads(run_occwm("eval", "--model", str(model), "--task", "next", "--data", str(data),
                             "--json").stdout)
    assert "person" in r["per_class_iou"]
    assert r["frames_evaluated"] == 16


def test_a_12_class_model_refuses_13_class_data(tmp_path, run_occwm):
    exp = tiny_model(tmp_path / "export12", 12)
    model = tmp_path / "tiny12.occwm"
    run_occwm("convert", str(exp), "-o", str(model))
    data = person_sequence(tmp_path / "people.occseq")
    r = run_occwm("eval", "--model", str(model), "--task", "next", "--data", str(data), check=False)
    assert r.returncode == 1
    assert "class table (13 classes" in r.stderr and "(12 classes" in r.stderr, r.stderr
