"""Export trained models for the C++ runtime: safetensors weights + one JSON config.

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.export --tokenizer T --world W --out DIR

writes
    DIR/model.json                 every hyperparameter, the pose encoding, the class table,
                                   conventions, the tensor tables (name, dtype, shape, sha256)
    DIR/tokenizer.safetensors      the tokenizer's state_dict
    DIR/world_model.safetensors    the world model's state_dict (when --world is given)

Tensor names are the models' state_dict names (docs/model.md "Stable parameter names"), minus
BatchNorm's `num_batches_tracked` counters (training bookkeeping; nothing reads them). Weights
stay float32, as trained. The format is documented in docs/export-format.md: that document is
the contract the C++ converter consumes.

safetensors is written and read here directly (no Debian package provides it): an 8-byte
little-endian header length N, N bytes of JSON header ({name: {dtype, shape, data_offsets}},
plus "__metadata__" of string pairs), padded with spaces to a multiple of 8, then the raw
little-endian tensor bytes, contiguous, in header order. Tensors are ordered by element size
(largest first) then name, as the reference implementation does, so every tensor starts at an
offset aligned to its element size when the file is memory-mapped. No pickle anywhere.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import struct
from pathlib import Path
from typing import Dict, Optional, Tuple

import numpy as np
import torch

from occwm import classes as occ_classes
from occwm.fileio import write_bytes_atomic
from occwm.model.config import ModelConfig
from occwm.model.pose import POSE_DIM, POSE_ENCODING
from occwm.model.tokenizer import OccTokenizer
from occwm.model.world_model import RoboOccWorld

EXPORT_FORMAT = "occwm-model"
EXPORT_VERSION = 1

# safetensors dtype name -> (torch dtype, numpy little-endian dtype, element size)
DTYPES = {
    "F64": (torch.float64, "<f8", 8), "F32": (torch.float32, "<f4", 4), "F16": (torch.float16, "<f2", 2),
    "BF16": (torch.bfloat16, "<i2", 2), "I64": (torch.int64, "<i8", 8), "I32": (torch.int32, "<i4", 4),
    "I16": (torch.int16, "<i2", 2), "I8": (torch.int8, "i1", 1), "U8": (torch.uint8, "u1", 1),
    "BOOL": (torch.bool, "?", 1),
}
TORCH_TO_ST = {v[0]: k for k, v in DTYPES.items()}
MAX_HEADER = 100 * 1024 * 1024


# ---------------------------------------------------------------------------------------------
# safetensors


def tensor_bytes(t: torch.Tensor) -> bytes:
    """Raw little-endian bytes of a tensor, C order."""
    t = t.detach().cpu().contiguous()
    if t.dtype == torch.bfloat16:
        t = t.view(torch.int16)
    if t.dtype not in TORCH_TO_ST and t.dtype != torch.int16:
        raise TypeError(f"dtype {t.dtype} has no safetensors name here")
    arr = t.numpy()
    return arr.astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()


def safetensors_bytes(tensors: Dict[str, torch.Tensor], metadata: Optional[Dict[str, str]] = None) -> bytes:
    for k in tensors:
        if k == "__metadata__":
            raise ValueError("'__metadata__' is reserved")
    order = sorted(tensors, key=lambda k: (-DTYPES[TORCH_TO_ST[tensors[k].dtype]][2], k))
    header, chunks, offset = {}, [], 0
    for name in order:
        t = tensors[name]
        data = tensor_bytes(t)
        header[name] = {"dtype": TORCH_TO_ST[t.dtype], "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    if metadata:
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in metadata.items()):
            raise TypeError("safetensors metadata must map str to str")
        header["__metadata__"] = dict(metadata)
    text = json.dumps(header, separators=(",", ":")).encode("utf-8")
    text += b" " * ((-len(text)) % 8)  # pad so the data starts 8-byte aligned
    return struct.pack("<Q", len(text)) + text + b"".join(chunks)


def save_safetensors(path, tensors: Dict[str, torch.Tensor], metadata: Optional[Dict[str, str]] = None) -> bytes:
    data = safetensors_bytes(tensors, metadata)
    write_bytes_atomic(path, data)
    return data


def parse_safetensors(data: bytes, name: str = "<memory>") -> Tuple[Dict[str, torch.Tensor], Dict[str, str]]:
    """Checks and decodes a safetensors buffer; raises ValueError naming the problem."""
    if len(data) < 8:
        raise ValueError(f"{name}: too short for a safetensors header")
    (n,) = struct.unpack_from("<Q", data, 0)
    if n > MAX_HEADER or 8 + n > len(data):
        raise ValueError(f"{name}: header length {n} exceeds the file")
    try:
        header = json.loads(data[8:8 + n].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{name}: header is not JSON ({e})") from None
    if not isinstance(header, dict):
        raise ValueError(f"{name}: header is not a JSON object")
    metadata = header.pop("__metadata__", {}) or {}
    if not isinstance(metadata, dict) or not all(isinstance(v, str) for v in metadata.values()):
        raise ValueError(f"{name}: __metadata__ must map strings to strings")
    body = memoryview(data)[8 + n:]
    entries = []
    for key, e in header.items():
        if not isinstance(e, dict) or e.get("dtype") not in DTYPES:
            raise ValueError(f"{name}: tensor {key!r} has no known dtype")
        shape, offs = e.get("shape"), e.get("data_offsets")
        if not isinstance(shape, list) or not all(isinstance(s, int) and s >= 0 for s in shape):
            raise ValueError(f"{name}: tensor {key!r} has a bad shape")
        if not (isinstance(offs, list) and len(offs) == 2 and all(isinstance(o, int) for o in offs)):
            raise ValueError(f"{name}: tensor {key!r} has bad data_offsets")
        size = DTYPES[e["dtype"]][2] * int(np.prod(shape, dtype=np.int64))
        if offs[1] - offs[0] != size or offs[0] < 0:
            raise ValueError(f"{name}: tensor {key!r} spans {offs}, its shape needs {size} bytes")
        entries.append((offs[0], offs[1], key, e))
    entries.sort()
    at = 0
    for begin, end, key, _ in entries:  # contiguous, no overlap, no hole
        if begin != at:
            raise ValueError(f"{name}: tensor {key!r} starts at {begin}, expected {at}")
        at = end
    if at != len(body):
        raise ValueError(f"{name}: data is {len(body)} bytes, the tensors cover {at}")
    tensors = {}
    for begin, end, key, e in entries:
        tdtype, npdtype, _ = DTYPES[e["dtype"]]
        arr = np.frombuffer(body[begin:end], dtype=npdtype).copy().reshape(e["shape"])
        t = torch.from_numpy(arr)
        tensors[key] = t.view(torch.bfloat16) if tdtype == torch.bfloat16 else t
    return tensors, metadata


def load_safetensors(path) -> Tuple[Dict[str, torch.Tensor], Dict[str, str]]:
    return parse_safetensors(Path(path).read_bytes(), str(path))


# ---------------------------------------------------------------------------------------------
# The model export


def exported_state(model: torch.nn.Module) -> Dict[str, torch.Tensor]:
    """state_dict minus BatchNorm's num_batches_tracked, detached on the CPU."""
    return {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()
            if not k.endswith("num_batches_tracked")}


def tensor_table(sd: Dict[str, torch.Tensor]) -> Dict[str, dict]:
    return {k: {"dtype": TORCH_TO_ST[v.dtype], "shape": list(v.shape),
                "sha256": hashlib.sha256(tensor_bytes(v)).hexdigest()} for k, v in sorted(sd.items())}


def pose_encoding_spec(uses_pose: bool) -> dict:
    fields = [f"{part}.{f}" for part in ("cam", "grid") for f in
              ("tx", "ty", "tz", "r00", "r10", "r20", "r01", "r11", "r21")]
    return {
        "name": POSE_ENCODING,
        "dim": POSE_DIM,
        "used_by_world_model": uses_pose,
        "definition": ("input frame t (whose output forecasts frame t+1): cam_rel = inv(C_t) C_{t+1}, "
                       "grid_rel = inv(G_t) G_{t+1}; C = cam_to_world (OpenCV camera axes), G = grid_to_world "
                       "(metres); each transform as translation (3) then the first two columns of its "
                       "rotation (6), camera first; computed in float64 and fed as float32"),
        "fields": fields,  # rNM = R[N][M], so r00 r10 r20 is the first column
        "identity": [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] * 2,
    }


def geo_state(geo: torch.nn.Module) -> Dict[str, torch.Tensor]:
    """The geometry head's state_dict as exported: prior_scale (a 0-d parameter) as shape (1,),
    every other tensor as is."""
    sd = exported_state(geo)
    sd["prior_scale"] = sd["prior_scale"].reshape(1)
    return sd


def model_json(mcfg: ModelConfig, tok_sd: Dict[str, torch.Tensor], world_sd: Optional[Dict[str, torch.Tensor]],
               provenance: dict, geo_sd: Optional[Dict[str, torch.Tensor]] = None) -> dict:
    t, w = mcfg.tokenizer, mcfg.world_model
    doc = {
        "format": EXPORT_FORMAT,
        "format_version": EXPORT_VERSION,
        "preset": mcfg.name,
        "config": mcfg.to_dict(),  # every hyperparameter of both stages (occwm.model.config)
        "grid": {"dims": list(t.grid), "voxel_size": occ_classes.VOXEL_SIZE, "axes": "X, Y, Z (Z = height)"},
        # The tokenizer's num_classes entries: the standard table, then person (the people track).
        "classes": [{"id": c.id, "name": c.name, "rgb": list(c.rgb)}
                    for c in (occ_classes.class_entry(i) for i in range(t.num_classes))],
        "unknown": {"label": t.unknown_label, "embedding_row": t.num_classes,
                    "note": "input only: the decoder and every forecast predict classes 0..num_classes-1"},
        "tokens": {"hw": [t.grid[0] // 2, t.grid[1] // 2], "codebook_size": t.codebook_size,
                   "code_dim": t.code_dim, "nearest": "squared L2, lowest index on ties"},
        "pose_encoding": pose_encoding_spec(w.uses_pose),
        "world_model": None if world_sd is None else {
            "variant": w.variant, "uses_hsta": w.uses_hsta, "uses_ccsa": w.uses_ccsa, "uses_pose": w.uses_pose,
            "file": "world_model.safetensors", "tensors": tensor_table(world_sd),
            "autoregressive_feedback": "argmax codes of the forecast, fed back directly (no decode/re-encode)",
        },
        "tokenizer": {"file": "tokenizer.safetensors", "tensors": tensor_table(tok_sd)},
        "dropped_tensors": "BatchNorm num_batches_tracked (training counters)",
        "provenance": provenance,
    }
    if geo_sd is not None:  # roboocc-geo only: the paper variants' model.json is unchanged
        doc["variant"] = mcfg.variant
        doc["geo_head"] = {
            "file": "geo_head.safetensors", "tensors": tensor_table(geo_sd),
            "warp": "nearest source code (0..11, 12 unknown source, 13 outside), trilinear code "
                    "histogram, sub-voxel offset; the last frame, or the last forecast in a rollout",
        }
    return doc


def export(tokenizer: OccTokenizer, world: Optional[RoboOccWorld], mcfg: ModelConfig, out_dir,
           provenance: Optional[dict] = None, geo: Optional[torch.nn.Module] = None) -> dict:
    """Writes model.json + the safetensors files; returns the JSON written."""
    from occwm.train.common import write_json
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tok_sd = exported_state(tokenizer)
    world_sd = exported_state(world) if world is not None else None
    if world_sd is not None and not torch.equal(world_sd["input_embed.codebook"], tok_sd["codebook.embedding.weight"]):
        raise ValueError("the world model's input_embed.codebook is not this tokenizer's codebook")
    cfg_text = json.dumps(mcfg.to_dict(), sort_keys=True)
    meta = {"format": EXPORT_FORMAT, "format_version": str(EXPORT_VERSION), "config": cfg_text}
    save_safetensors(out / "tokenizer.safetensors", tok_sd, {**meta, "part": "tokenizer"})
    if world_sd is not None:
        save_safetensors(out / "world_model.safetensors", world_sd, {**meta, "part": "world_model",
                                                                     "variant": mcfg.world_model.variant})
    geo_sd = None
    if geo is not None:
        if mcfg.geo_head is None or world_sd is None:
            raise ValueError("a geometry head needs a config with geo_head and a world model")
        geo_sd = geo_state(geo)
        save_safetensors(out / "geo_head.safetensors", geo_sd, {**meta, "part": "geo_head"})
    doc = model_json(mcfg, tok_sd, world_sd, provenance or {}, geo_sd)
    write_json(out / "model.json", doc)
    return doc


def load_export(out_dir) -> Tuple[OccTokenizer, Optional[RoboOccWorld], ModelConfig]:
    """Rebuilds the models from an export directory (the inverse of export())."""
    d = Path(out_dir)
    doc = json.loads((d / "model.json").read_text())
    if doc.get("format") != EXPORT_FORMAT or doc.get("format_version") != EXPORT_VERSION:
        raise ValueError(f"{d}: not an {EXPORT_FORMAT} v{EXPORT_VERSION} export")
    mcfg = ModelConfig.from_dict(doc["config"])

    def build(module, file):
        sd, _ = load_safetensors(d / file)
        missing, unexpected = module.load_state_dict(sd, strict=False)
        missing = [k for k in missing if not k.endswith("num_batches_tracked")]
        if missing or unexpected:
            raise ValueError(f"{d / file}: missing {missing}, unexpected {unexpected}")
        return module.eval()

    tok = build(OccTokenizer(mcfg.tokenizer), doc["tokenizer"]["file"])
    world = build(RoboOccWorld(mcfg.world_model), doc["world_model"]["file"]) if doc["world_model"] else None
    return tok, world, mcfg


def load_export_geo(out_dir):
    """The geometry head of a roboocc-geo export (occwm.model.geo.GeoHead), None without one."""
    from occwm.model.geo import GeoHead
    d = Path(out_dir)
    doc = json.loads((d / "model.json").read_text())
    if not doc.get("geo_head"):
        return None
    mcfg = ModelConfig.from_dict(doc["config"])
    sd, _ = load_safetensors(d / doc["geo_head"]["file"])
    sd["prior_scale"] = sd["prior_scale"].reshape(())
    head = GeoHead(mcfg.geo_head)
    head.load_state_dict(sd)
    return head.eval()


def main(argv=None) -> None:
    from occwm.train.common import load_model_file
    p = argparse.ArgumentParser(description="Export tokenizer (+ world model) to safetensors + model.json")
    p.add_argument("--tokenizer", default="", help="tokenizer.pt (stage 1 model file)")
    p.add_argument("--world", default="", help="world.pt (stage 2 model file); optional")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--geo", default="",
                   help="geo.pt (occwm.train.train_geo): add the geometry head (variant roboocc-geo)")
    p.add_argument("--from-export", default="",
                   help="take tokenizer and world model from this export directory instead of .pt files")
    p.add_argument("--provenance", default="", help="JSON object merged into the provenance")
    a = p.parse_args(argv)
    if a.from_export:
        return export_from(a)
    if not a.tokenizer:
        p.error("give --tokenizer (or --from-export)")

    tmf = load_model_file(a.tokenizer, "tokenizer")
    tok = OccTokenizer(tmf["config"].tokenizer)
    tok.load_state_dict(tmf["state_dict"])
    mcfg, world, prov = tmf["config"], None, {"tokenizer_file": str(a.tokenizer), "tokenizer_hash": tmf["hash"],
                                              "tokenizer_step": tmf["step"], "torch": torch.__version__}
    if a.world:
        wmf = load_model_file(a.world, "world_model")
        if wmf.get("tokenizer_hash") != tmf["hash"]:
            raise SystemExit(f"{a.world} was trained with another tokenizer than {a.tokenizer}")
        mcfg = ModelConfig(name=wmf["config"].name, tokenizer=tmf["config"].tokenizer,
                           world_model=wmf["config"].world_model)
        world = RoboOccWorld(mcfg.world_model)
        world.load_state_dict(wmf["state_dict"])
        prov.update({"world_file": str(a.world), "world_hash": wmf["hash"], "world_step": wmf["step"]})
    doc = export(tok, world, mcfg, a.out, prov)
    n = len(doc["tokenizer"]["tensors"]) + (len(doc["world_model"]["tensors"]) if doc["world_model"] else 0)
    print(f"export: {n} tensors ({mcfg.name}{', ' + mcfg.world_model.variant if world else ''}) -> {a.out}")


def export_from(a) -> None:
    """An existing export's tokenizer and world model, plus the geometry head of --geo."""
    import dataclasses
    from occwm.train.train_geo import load_head
    tok, world, mcfg = load_export(a.from_export)
    src = json.loads((Path(a.from_export) / "model.json").read_text())
    prov = dict(src.get("provenance", {}))
    prov["base_export"] = str(a.from_export)
    geo = None
    if a.geo:
        if world is None:
            raise SystemExit("--geo needs an export with a world model")
        geo = load_head(a.geo)
        gd = torch_load_geo_file(a.geo)
        mcfg = dataclasses.replace(mcfg, geo_head=geo.cfg)
        extra = json.loads(gd.get("extra_json", "{}"))
        prov.update({"geo_file": str(a.geo), "geo_step": gd.get("step"),
                     "geo_train_wall_s": extra.get("train_wall_s")})
    if a.provenance:
        prov.update(json.loads(a.provenance))
    doc = export(tok, world, mcfg, a.out, prov, geo)
    n = sum(len(doc[k]["tensors"]) for k in ("tokenizer", "world_model", "geo_head") if doc.get(k))
    print(f"export: {n} tensors ({mcfg.name}, {mcfg.variant}) -> {a.out}")


def torch_load_geo_file(path) -> dict:
    from occwm.train.common import torch_load
    d = torch_load(path, trusted=Path(path).name == "ckpt.pt")
    return d.get("model_file", d)


if __name__ == "__main__":
    main()
