"""`occwm inspect --graph`: the loaded graph through the blocks' descriptions
(runtime/internal/occwm/block_description.h). Every tensor of the file appears exactly once, in
the block that uses it, so a described block or a part that forgot a tensor is caught (the
small tensors a block reads as numbers, ALiBi slopes and prior scales, appear as their values
under their field, one per tensor); the blocks carry their schema fields."""
import json
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MODELS = ["roboocc-small", "roboocc-geo-small", "roboocc-aligned-small"]


def tensors_in(node, out):
    if isinstance(node, dict):
        if "tensor" in node and "shape" in node:
            out.append((node["tensor"], node["shape"]))
        for v in node.values():
            tensors_in(v, out)
    elif isinstance(node, list):
        for v in node:
            tensors_in(v, out)
    return out


VALUE_FIELDS = ("alibi_slopes", "prior_scale")  # tensors the graph holds as numbers


def value_fields(node, out):
    if isinstance(node, dict):
        for k, v in node.items():
            if k in VALUE_FIELDS:
                out.append(k)
            value_fields(v, out)
    elif isinstance(node, list):
        for v in node:
            value_fields(v, out)
    return out


def inspect(occwm_bin, model, *flags):
    r = subprocess.run([str(occwm_bin), "inspect", *flags, str(REPO / "models" / f"{model}.occwm")],
                       check=True, capture_output=True, text=True)
    return json.loads(r.stdout)


@pytest.mark.parametrize("model", MODELS)
def test_every_tensor_once_in_its_block(occwm_bin, model):
    graph = inspect(occwm_bin, model, "--graph")
    table = {t["name"]: t["shape"] for t in inspect(occwm_bin, model, "--json")["tensors"]}
    seen = tensors_in(graph, [])
    names = [n for n, _ in seen]
    assert len(names) == len(set(names)), "a tensor listed twice"
    as_values = sorted(n.rsplit(".", 1)[-1] for n in set(table) - set(names))
    assert sorted(value_fields(graph, [])) == as_values, set(table) - set(names)
    assert set(names) <= set(table)
    for name, shape in seen:
        assert table[name] == shape, name


def test_blocks_carry_their_schema_fields(occwm_bin):
    g = inspect(occwm_bin, "roboocc-aligned-small", "--graph")
    a = g["aligned"]
    assert (a["grid"], a["num_classes"], a["pool"], a["history"]) == ([60, 60, 36], 13, 2, 16)
    assert a["gate_power"] == 2.0 and a["prior_known"] is True
    assert (a["embed"]["in_features"], a["embed"]["out_features"]) == (2 * 15 * 36, 32)
    layer = g["world_model"]["encoder"][0]
    assert layer["ccsa"]["attn"]["heads"] * layer["ccsa"]["attn"]["head_dim"] == 32
    assert layer["hsta"]["short_branch"]["conv1"]["kernel"][0] >= 1
    geo = inspect(occwm_bin, "roboocc-geo-small", "--graph")["geo_head"]
    assert [b["depthwise"]["dilation"] for b in geo["blocks"]] and geo["history"] == 16
