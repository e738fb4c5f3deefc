"""occwm.export: the safetensors writer/reader and the model export round trip (bit-exact)."""
import json
import struct
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm import export as ex  # noqa: E402
from occwm.model import OccTokenizer, RoboOccWorld, get_config  # noqa: E402
from occwm.train.common import model_file_payload, state_dict_hash  # noqa: E402

torch.set_num_threads(1)


def all_dtypes():
    g = torch.Generator().manual_seed(0)
    return {
        "f64": torch.randn(3, 2, generator=g, dtype=torch.float64),
        "f32": torch.randn(2, 3, 4, generator=g),
        "f16": torch.randn(5, generator=g).half(),
        "bf16": torch.randn(7, generator=g).bfloat16(),
        "i64": torch.randint(-2**40, 2**40, (3,), generator=g),
        "i32": torch.randint(-2**30, 2**30, (2, 2), generator=g, dtype=torch.int32),
        "i16": torch.randint(-2**14, 2**14, (3,), generator=g, dtype=torch.int16),
        "i8": torch.randint(-100, 100, (9,), generator=g, dtype=torch.int8),
        "u8": torch.randint(0, 255, (4, 1), generator=g, dtype=torch.uint8),
        "bool": torch.tensor([True, False, True]),
        "scalar": torch.tensor(1.5),
        "empty": torch.zeros(0, 3),
    }


def test_safetensors_round_trip_all_dtypes():
    t = all_dtypes()
    data = ex.safetensors_bytes(t, {"a": "b", "config": json.dumps({"x": 1})})
    (n,) = struct.unpack_from("<Q", data, 0)
    assert n % 8 == 0 and data[8:9] == b"{"
    back, meta = ex.parse_safetensors(data)
    assert meta == {"a": "b", "config": '{"x": 1}'}
    assert back.keys() == t.keys()
    for k in t:
        assert back[k].dtype == t[k].dtype and back[k].shape == t[k].shape, k
        assert torch.equal(back[k], t[k]), k
    assert ex.safetensors_bytes(back, meta) == data  # writing is deterministic


def test_safetensors_layout_is_aligned_and_contiguous():
    data = ex.safetensors_bytes(all_dtypes())
    (n,) = struct.unpack_from("<Q", data, 0)
    header = json.loads(data[8:8 + n])
    spans = sorted(e["data_offsets"] + [ex.DTYPES[e["dtype"]][2]] for e in header.values())
    at = 0
    for begin, end, size in spans:
        assert begin == at and begin % size == 0  # contiguous, naturally aligned (8-byte base)
        at = end
    assert 8 + n + at == len(data)


def test_safetensors_known_bytes():
    # A hand-built file: the reader must not depend on our writer's choices.
    header = b'{"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"__metadata__":{"k":"v"}}'
    data = struct.pack("<Q", len(header)) + header + struct.pack("<2f", 1.0, -2.5)
    t, meta = ex.parse_safetensors(data)
    assert meta == {"k": "v"} and torch.equal(t["w"], torch.tensor([1.0, -2.5]))


@pytest.mark.parametrize("mutate,message", [
    (lambda d: d[:6], "too short"),
    (lambda d: struct.pack("<Q", 10**6) + d[8:], "exceeds"),
    (lambda d: d[:-1], "data is"),
    (lambda d: d.replace(b'"F32"', b'"F99"'), "dtype"),
    (lambda d: d.replace(b'"shape":[3]', b'"shape":[4]'), "needs"),
    (lambda d: d[:8] + b"[" + d[9:], "not"),
])
def test_safetensors_rejects_damage(mutate, message):
    data = ex.safetensors_bytes({"w": torch.ones(2), "v": torch.ones(3)})
    with pytest.raises(ValueError, match=message):
        ex.parse_safetensors(mutate(data))


def random_models(preset="small", variant="roboocc", seed=0):
    torch.manual_seed(seed)
    cfg = get_config(preset, variant)
    tok, world = OccTokenizer(cfg.tokenizer), RoboOccWorld(cfg.world_model)
    world.load_codebook(tok.codebook.embedding.weight.detach())
    with torch.no_grad():  # non-trivial buffers and modulation, so that everything is checked
        for m in world.modules():
            if isinstance(m, torch.nn.BatchNorm3d):
                m.running_mean.normal_()
                m.running_var.uniform_(0.5, 2)
                m.num_batches_tracked.fill_(7)
        for n, p in world.named_parameters():
            if "modulation" in n:
                p.normal_(std=0.1)
    return cfg, tok.eval(), world.eval()


@pytest.mark.parametrize("variant", ["roboocc", "occworld"])
def test_export_round_trip_bit_exact(tmp_path, variant):
    cfg, tok, world = random_models(variant=variant)
    doc = ex.export(tok, world, cfg, tmp_path / "a", {"note": "test"})
    tok2, world2, cfg2 = ex.load_export(tmp_path / "a")
    assert cfg2.to_dict() == cfg.to_dict()
    for a, b in ((tok, tok2), (world, world2)):
        for k, v in a.state_dict().items():
            if not k.endswith("num_batches_tracked"):
                assert torch.equal(v, b.state_dict()[k]), k
    # same outputs, and re-exporting gives the same bytes
    g = torch.Generator().manual_seed(3)
    tokens = torch.randint(0, 512, (1, 3, 30, 30), generator=g)
    poses = torch.randn(1, 3, 18, generator=g)
    with torch.no_grad():
        assert torch.equal(world(tokens, poses), world2(tokens, poses))
    ex.export(tok2, world2, cfg2, tmp_path / "b", {"note": "test"})
    for f in ("tokenizer.safetensors", "world_model.safetensors", "model.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    # the JSON lists exactly the exported tensors, with their checksums
    sd, meta = ex.load_safetensors(tmp_path / "a" / "world_model.safetensors")
    assert set(doc["world_model"]["tensors"]) == set(sd) == {k for k in world.state_dict() if "num_batches" not in k}
    assert json.loads(meta["config"]) == json.loads(json.dumps(cfg.to_dict())) and meta["variant"] == variant
    for name, e in doc["world_model"]["tensors"].items():
        assert e["shape"] == list(sd[name].shape) and e["dtype"] == "F32"


def test_model_json_contents(tmp_path):
    cfg, tok, world = random_models()
    doc = ex.export(tok, world, cfg, tmp_path, {})
    on_disk = json.loads((tmp_path / "model.json").read_text())
    assert on_disk == json.loads(json.dumps(doc))
    assert on_disk["format"] == "occwm-model" and on_disk["format_version"] == 1
    assert on_disk["config"]["world_model"]["attn_window"] == 16
    assert on_disk["pose_encoding"]["name"] == "rel_cam_grid_9d_x2" and len(on_disk["pose_encoding"]["fields"]) == 18
    assert [c["name"] for c in on_disk["classes"]][:3] == ["empty", "ceiling", "floor"]
    assert on_disk["classes"][1]["rgb"] == [214, 8, 40]
    assert on_disk["unknown"] == {"label": 255, "embedding_row": 12, "note": on_disk["unknown"]["note"]}
    assert "class_embed.embedding.weight" in on_disk["tokenizer"]["tensors"]
    assert "encoder.layers.0.hsta.long.norm.running_var" in on_disk["world_model"]["tensors"]


def test_export_cli_from_model_files(tmp_path):
    cfg, tok, world = random_models()
    tmf = model_file_payload("tokenizer", tok, cfg, 5, {})
    torch.save(tmf, tmp_path / "tokenizer.pt")
    torch.save(model_file_payload("world_model", world, cfg, 7, {"tokenizer_hash": tmf["hash"]}), tmp_path / "world.pt")
    ex.main(["--tokenizer", str(tmp_path / "tokenizer.pt"), "--world", str(tmp_path / "world.pt"),
             "--out", str(tmp_path / "out")])
    doc = json.loads((tmp_path / "out" / "model.json").read_text())
    assert doc["provenance"]["tokenizer_hash"] == tmf["hash"] and doc["provenance"]["world_step"] == 7
    assert tmf["hash"] == state_dict_hash(tok.state_dict(), cfg.to_dict())
    # a world model trained on another tokenizer is refused
    torch.save(model_file_payload("world_model", world, cfg, 7, {"tokenizer_hash": "0" * 64}), tmp_path / "w2.pt")
    with pytest.raises(SystemExit):
        ex.main(["--tokenizer", str(tmp_path / "tokenizer.pt"), "--world", str(tmp_path / "w2.pt"),
                 "--out", str(tmp_path / "out2")])
