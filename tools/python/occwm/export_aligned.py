"""Export a trained aligned world model (variant roboocc-aligned, occwm.model.aligned) as a model
directory `occwm convert` reads (docs/export-format.md): model.json + world_model.safetensors,
no tokenizer (the model reads labels through its history warp, not tokens).

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.export_aligned \
        --model runs/aligned/aligned.pt --out models/roboocc-aligned-small [--name NAME]

model.json carries the world model's and the aligned block's configs (`config.world_model`,
`config.aligned`), the K-entry class table (the standard table + person), the pose encoding and
the provenance (the training run's config and wall time).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Optional


from occwm import classes as occ_classes
from occwm.export import (EXPORT_FORMAT, EXPORT_VERSION, exported_state, pose_encoding_spec,
                          save_safetensors, tensor_table)
from occwm.model.aligned import AlignedWorld

VARIANT = "roboocc-aligned"


def aligned_state(model: AlignedWorld):
    """The state_dict as exported: prior_scale (0-d) as shape (1,)."""
    sd = exported_state(model)
    sd["prior_scale"] = sd["prior_scale"].reshape(1)
    return sd


def model_json(model: AlignedWorld, sd, name: str, provenance: dict) -> dict:
    w, a = model.cfg, model.acfg
    return {
        "format": EXPORT_FORMAT,
        "format_version": EXPORT_VERSION,
        "preset": name,
        "variant": VARIANT,
        "config": {"name": name, "world_model": dataclasses.asdict(w), "aligned": dataclasses.asdict(a)},
        "grid": {"dims": list(a.grid), "voxel_size": occ_classes.VOXEL_SIZE, "axes": "X, Y, Z (Z = height)"},
        "classes": [{"id": c.id, "name": c.name, "rgb": list(c.rgb)}
                    for c in (occ_classes.class_entry(i) for i in range(a.num_classes))],
        "unknown": {"label": occ_classes.UNKNOWN, "note": "input only: forecasts predict classes 0..K-1"},
        "pose_encoding": pose_encoding_spec(w.uses_pose),
        "tokenizer": None,
        "world_model": {
            "variant": w.variant, "uses_hsta": w.uses_hsta, "uses_ccsa": w.uses_ccsa, "uses_pose": w.uses_pose,
            "file": "world_model.safetensors", "tensors": tensor_table(sd),
            "input": "the history warped into the next grid: the vote's and the newest frame's code "
                     "histograms (K classes, unknown, outside), pooled 2 x 2 in x, y -> embed",
            "output": "norm -> unpool to pool^2 Z K logits per cell, + prior_scale log(vote + eps)"
                      + (f"; the residual times (1 - m)^{a.gate_power}" if a.gate_power > 0 else ""),
        },
        "dropped_tensors": "BatchNorm num_batches_tracked (training counters)",
        "provenance": provenance,
    }


def export(model: AlignedWorld, out_dir, name: str = "aligned", provenance: Optional[dict] = None) -> dict:
    from occwm.train.common import write_json
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sd = aligned_state(model)
    cfg = {"name": name, "world_model": dataclasses.asdict(model.cfg), "aligned": dataclasses.asdict(model.acfg)}
    meta = {"format": EXPORT_FORMAT, "format_version": str(EXPORT_VERSION),
            "config": json.dumps(cfg, sort_keys=True), "part": "world_model", "variant": VARIANT}
    save_safetensors(out / "world_model.safetensors", sd, meta)
    doc = model_json(model, sd, name, provenance or {})
    write_json(out / "model.json", doc)
    return doc


def load_export(out_dir) -> AlignedWorld:
    """The model of an export written by `export` (eval mode)."""
    from occwm.export import load_safetensors
    from occwm.model.aligned import AlignedConfig
    from occwm.model.config import WorldModelConfig, config_from_dict
    d = Path(out_dir)
    doc = json.loads((d / "model.json").read_text())
    if doc.get("variant") != VARIANT:
        raise ValueError(f"{d}: variant {doc.get('variant')!r}, expected {VARIANT!r}")
    model = AlignedWorld(config_from_dict(WorldModelConfig, doc["config"]["world_model"]),
                         config_from_dict(AlignedConfig, doc["config"]["aligned"]))
    sd, _ = load_safetensors(d / doc["world_model"]["file"])
    sd["prior_scale"] = sd["prior_scale"].reshape(())
    model.load_state_dict(sd)
    return model.eval()


def main(argv=None) -> None:
    from occwm.train.common import read_model_file
    from occwm.train.train_aligned import model_from_file
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True, help="aligned.pt (occwm.train.train_aligned)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--name", default="aligned-small")
    a = ap.parse_args(argv)
    d = read_model_file(a.model, "aligned_world")  # read once: the model and its provenance
    model = model_from_file(d)
    extra = json.loads(d.get("extra_json", "{}"))
    prov = {"model_file": str(a.model), "steps": d.get("step"), "train_wall_s": extra.get("train_wall_s")}
    doc = export(model, a.out, a.name, prov)
    print(f"{a.out}: {len(doc['world_model']['tensors'])} tensors")


if __name__ == "__main__":
    main()
