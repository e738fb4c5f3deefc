"""Exports a reference model to ONNX for the ONNX Runtime side of `occwm bench`, with the bench's
inputs and the PyTorch outputs every engine is checked against.

    PYTHONPATH=tools/python /usr/bin/python3 benchmarks/onnx_export.py \
        --export models/roboocc-small --sequence S.occseq --out DIR

DIR receives:
- tokenizer.onnx: labels (1, X, Y, Z) uint8 -> tokens (1, X/2, Y/2) int64 (`OccTokenizer.tokenize`).
- forecast_full.onnx: tokens (1, H, X/2, Y/2) int64 and poses (1, H, pose_dim) -> the last frame's
  argmax codes (1, X/2, Y/2) int64 and classes (1, X, Y, Z) uint8: `forward_full` over the
  window and `decode_tokens`, as the PyTorch full-window path (OccWorld's inference).
- step.onnx: the streaming step (`RoboOccWorld.step`): token frame (1, X/2, Y/2), pose
  (1, pose_dim) and every state tensor (`state_i`, in `manifest.json` order) -> codes, classes and
  the next state (`next_state_i`). The state is the reference's StreamState flattened: each causal
  conv's last k_t - 1 inputs and each attention layer's K and V of the last <= W frames (their
  frame axis is dynamic: it grows from 0 to W, then stays at W).
- geo.onnx, for a geometry-head export (`roboocc-geo`, a token-free head) instead of the two world
  graphs: the history's labels (H_geo, X, Y, Z) uint8, newest first, their grid_to_world and the
  next frame's (float64) -> classes (X, Y, Z) uint8: the warp of every history frame into the next
  grid (nearest code, trilinear code histogram, sub-voxel offset: occwm.model.geo's warp, written
  with tensor ops so that it traces: a gather per corner and ScatterElements with add), the mean
  histogram and the head.
- *.bin raw little-endian arrays named in manifest.json: the history's labels, tokens and poses,
  the initial (empty) state, and the reference outputs at the check point (predict frame H from
  frames 0..H-1: full window and streaming from a fresh state).

Export notes: opset 17. torch 1.13 writes a LayerNorm without affine parameters with an empty
scale, which the ONNX checker rejects, so the exported copy gives those LayerNorms weight 1 and
bias 0 (the same function). The labels check of `ClassEmbedding.input_indices` is data-dependent
Python and is not part of the graph (the bench feeds valid labels).
"""
from __future__ import annotations

import argparse
import copy
import json
import sys
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from occwm.export import load_export
from occwm.train.data import read_scene

OPSET = 17


class Tokenize(nn.Module):
    def __init__(self, tok):
        super().__init__()
        self.tok = tok

    def forward(self, labels):
        return self.tok.tokenize(labels.long())


class Decode(nn.Module):
    """codes (1, h, w) -> classes (1, X, Y, Z) uint8."""

    def __init__(self, tok):
        super().__init__()
        self.tok = tok

    def forward(self, codes):
        return self.tok.decode_tokens(codes).argmax(1).to(torch.uint8)


class ForecastFull(nn.Module):
    def __init__(self, tok, world, uses_pose: bool):
        super().__init__()
        self.world, self.decode, self.uses_pose = world, Decode(tok), uses_pose

    def forward(self, tokens, poses):
        logits = self.world.forward_full(tokens, poses if self.uses_pose else None)
        codes = logits[:, :, -1].argmax(1)
        return codes, self.decode(codes)


def state_layout(world, hw):
    """[(cache key, slot or None)] in a fixed order, and the initial state tensors."""
    init = world.init_state(1, hw)
    layout, tensors = [], []
    for key in sorted(init.cache):
        value = init.cache[key]
        if isinstance(value, tuple):
            for slot, t in enumerate(value):
                layout.append((key, slot))
                tensors.append(t)
        else:
            layout.append((key, None))
            tensors.append(value)
    return layout, tensors


class Step(nn.Module):
    def __init__(self, tok, world, layout, uses_pose: bool):
        super().__init__()
        self.world, self.decode, self.layout, self.uses_pose = world, Decode(tok), layout, uses_pose

    def forward(self, token_frame, pose, *state):
        from occwm.model.world_model import StreamState
        cache = {}
        for (key, slot), t in zip(self.layout, state):
            if slot is None:
                cache[key] = t
            else:
                cache.setdefault(key, [None, None])[slot] = t
        cache = {k: tuple(v) if isinstance(v, list) else v for k, v in cache.items()}
        s = StreamState(frame=0, cache=cache)
        logits = self.world.step(s, token_frame, pose if self.uses_pose else None)
        codes = logits.argmax(1)
        out = []
        for key, slot in self.layout:
            out.append(s.cache[key] if slot is None else s.cache[key][slot])
        return (codes, self.decode(codes), *out)


class GeoForecast(nn.Module):
    """The geometry head's forecast as one traceable graph (see the module docstring)."""

    def __init__(self, geo, dims, voxel: float):
        super().__init__()
        from occwm.model.geo import NUM_CODES, SOURCE_OUTSIDE, SOURCE_UNKNOWN, UNKNOWN_LABEL
        self.geo, self.dims, self.voxel = geo, tuple(dims), float(voxel)
        self.codes, self.outside, self.unknown_code, self.unknown_label = \
            NUM_CODES, SOURCE_OUTSIDE, SOURCE_UNKNOWN, UNKNOWN_LABEL
        axes = [torch.arange(n, dtype=torch.float64) + 0.5 for n in dims]
        self.register_buffer("centres", torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3))

    def codes_at(self, labels, ix, iy, iz):
        """labels (F, N_src) int64 flat, integer coords (F, N) -> codes (F, N) 0..13."""
        nx, ny, nz = self.dims
        inside = (ix >= 0) & (iy >= 0) & (iz >= 0) & (ix < nx) & (iy < ny) & (iz < nz)
        flat = (ix.clamp(0, nx - 1) * ny + iy.clamp(0, ny - 1)) * nz + iz.clamp(0, nz - 1)
        v = torch.gather(labels, 1, flat)
        v = torch.where(v == self.unknown_label, torch.full_like(v, self.unknown_code), v)
        return torch.where(inside, v, torch.full_like(v, self.outside))

    def forward(self, labels, grid_to_world, next_grid_to_world):
        f = labels.shape[0]
        lab = labels.long().reshape(f, -1)
        rt = grid_to_world[:, :3, :3].transpose(1, 2)  # rigid inverse of each source frame
        inv_t = -(rt @ grid_to_world[:, :3, 3:])
        r = rt @ next_grid_to_world[:3, :3]  # (F, 3, 3)
        t = (rt @ next_grid_to_world[:3, 3:] + inv_t)[:, :, 0] / self.voxel  # (F, 3)
        q = self.centres[None] @ r.transpose(1, 2) + t[:, None, :]  # (F, N, 3)
        q0 = q[0:1]
        fl = torch.floor(q0)
        fi = fl.long()
        code = self.codes_at(lab[0:1], fi[..., 0], fi[..., 1], fi[..., 2])[0]
        offset = (q0[0] - fl[0] - 0.5).float().t()
        u = q - 0.5
        u0 = torch.floor(u)
        w1 = u - u0
        w0 = 1.0 - w1
        u0 = u0.long()
        soft = torch.zeros(f, self.codes, q.shape[1], dtype=torch.float64)
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = ((w1[..., 0] if dx else w0[..., 0]) * (w1[..., 1] if dy else w0[..., 1]) *
                         (w1[..., 2] if dz else w0[..., 2]))
                    c = self.codes_at(lab, u0[..., 0] + dx, u0[..., 1] + dy, u0[..., 2] + dz)
                    soft = soft.scatter_add(1, c[:, None, :], w[:, None, :])
        # Each frame's histogram rounded to float32 (as warp_features returns it), then the mean.
        soft = (soft.float().double().sum(0) / f).float()
        x = self.dims
        logits = self.geo(code.reshape(1, *x), soft.reshape(1, self.codes, *x),
                          offset.reshape(1, 3, *x))
        return logits.argmax(1)[0].to(torch.uint8)


def export_geo(geo, cfg, scene, voxel, hist, out: Path, manifest: dict, threads: int) -> None:
    """geo.onnx and its inputs: the history of frames 0..hist-1, targets hist..hist+6."""
    from occwm.model.geo import source_coords
    dims = tuple(cfg.tokenizer.grid)
    hg = geo.cfg.history
    src = list(range(hist - 1, max(-1, hist - 1 - hg), -1))  # newest first
    g = lambda m: np.asarray(m, dtype=np.float32).astype(np.float64)  # noqa: E731 (as source_coords)
    labels = torch.from_numpy(np.stack([scene.observed[t] for t in src]))
    g2w = torch.from_numpy(np.stack([g(scene.observed_grid_to_world[t]) for t in src]))
    nxt = torch.from_numpy(np.stack([g(scene.observed_grid_to_world[hist + i]) for i in range(7)]))
    module = GeoForecast(geo, dims, float(np.float32(voxel))).eval()
    with torch.no_grad():
        from occwm.model.geo import fuse_history, warp_features
        feats = [warp_features(scene.observed[t], source_coords(scene.observed_grid_to_world[t], scene.observed_grid_to_world[hist],
                                                              dims, voxel)) for t in src]
        code, soft, off = fuse_history(feats)
        ref = geo(code[None], soft[None], off[None], None).argmax(1)[0].to(torch.uint8)
        mine = module(labels, g2w, nxt[0])
        agree = float((mine == ref).double().mean())
        if agree < 0.999:
            raise SystemExit(f"onnx_export: the traceable warp agrees with the reference on only {agree:.4%}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(module, (labels, g2w, nxt[0]), str(out / "geo.onnx"), opset_version=OPSET,
                              input_names=["labels", "grid_to_world", "next_grid_to_world"],
                              output_names=["classes"], do_constant_folding=True)
    manifest["kind"] = "geo"
    manifest["geo_history"] = len(src)
    manifest["traced_warp_agrees"] = agree
    save(out, manifest, "geo_labels", labels.numpy())
    save(out, manifest, "geo_grid_to_world", g2w.numpy())
    save(out, manifest, "geo_next_grid_to_world", nxt.numpy())
    save(out, manifest, "ref_geo_classes", ref.numpy())


def affine_layernorms(module: nn.Module) -> int:
    """Replaces every LayerNorm without affine parameters by one with weight 1 and bias 0."""
    n = 0
    for name, child in list(module.named_children()):
        if isinstance(child, nn.LayerNorm) and not child.elementwise_affine:
            setattr(module, name, nn.LayerNorm(child.normalized_shape, eps=child.eps))
            n += 1
        else:
            n += affine_layernorms(child)
    return n


def save(out: Path, manifest: dict, name: str, array: np.ndarray) -> None:
    array = np.ascontiguousarray(array)
    (out / f"{name}.bin").write_bytes(array.tobytes())
    manifest["arrays"][name] = {"dtype": str(array.dtype), "shape": list(array.shape),
                                "file": f"{name}.bin"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--export", required=True, help="reference export dir (model.json + safetensors)")
    ap.add_argument("--sequence", required=True, help=".occseq with >= history + 7 frames")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default="", help="also write a summary of the export here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    tok, world, cfg = load_export(args.export)
    if world is None:
        raise SystemExit(f"{args.export}: tokenizer-only export, nothing to forecast with")
    tok.eval()
    world.eval()
    uses_pose = cfg.world_model.uses_pose
    hist = cfg.world_model.attn_window
    scene = read_scene(args.sequence)
    if len(scene) < hist + 7:
        raise SystemExit(f"{args.sequence}: {len(scene)} frames, need {hist + 7}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from occwm.export import load_export_geo
    geo = load_export_geo(args.export)
    if geo is not None and geo.cfg.token_input:
        raise SystemExit(f"{args.export}: a token-input geometry head is not exported to ONNX here")

    labels = torch.from_numpy(scene.observed[: hist + 7].copy())  # uint8 (T, X, Y, Z)
    poses = scene.observed_poses()[: hist + 6]  # (T - 1, pose_dim) row t: frame t -> t + 1
    manifest = {"history": hist, "uses_pose": uses_pose, "opset": OPSET, "arrays": {},
                "preset": cfg.name, "variant": cfg.world_model.variant}

    if geo is not None:
        from occwm import sequence as occseq
        voxel = float(occseq.read_sequence(args.sequence).grid.voxel_size)
        manifest["variant"] = cfg.variant
        export_geo(geo, cfg, scene, voxel, hist, out, manifest, args.threads)
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(Tokenize(copy.deepcopy(tok)), (labels[:1],), str(out / "tokenizer.onnx"),
                              opset_version=OPSET, input_names=["labels"], output_names=["tokens"])
        import onnx
        for f in ("tokenizer.onnx", "geo.onnx"):
            onnx.checker.check_model(str(out / f))
        save(out, manifest, "labels", labels.numpy())
        (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        if args.json:
            Path(args.json).write_text(json.dumps({"out": str(out), "kind": "geo", "opset": OPSET,
                                                   "traced_warp_agrees": manifest["traced_warp_agrees"],
                                                   "torch": torch.__version__, "onnx": onnx.__version__},
                                                  indent=2) + "\n")
        print(f"onnx_export: {out} (geometry head, {manifest['geo_history']} history frames)", file=sys.stderr)
        return 0

    manifest["kind"] = "world"
    with torch.no_grad():
        tokens = tok.tokenize(labels.long())  # (T, h, w)
        hw = tuple(tokens.shape[1:])
        # The reference outputs at the check point: predict frame `hist` from frames 0..hist-1.
        logits = world.forward_full(tokens[None, :hist], poses[None, :hist] if uses_pose else None)
        full_codes = logits[:, :, -1].argmax(1)
        full_classes = tok.decode_tokens(full_codes).argmax(1).to(torch.uint8)
        state = world.init_state(1, hw)
        for t in range(hist - 1):
            world.step(state, tokens[t:t + 1], poses[t:t + 1] if uses_pose else None)
        stream_codes = world.step(state, tokens[hist - 1:hist],
                                  poses[hist - 1:hist] if uses_pose else None).argmax(1)
        stream_classes = tok.decode_tokens(stream_codes).argmax(1).to(torch.uint8)

        ex_tok, ex_world = copy.deepcopy(tok), copy.deepcopy(world)
        fixed = affine_layernorms(ex_world) + affine_layernorms(ex_tok)
        layout, init = state_layout(ex_world, hw)
        manifest["layernorms_given_affine"] = fixed
        manifest["state"] = [{"key": k, "slot": s, "shape": list(t.shape)} for (k, s), t in zip(layout, init)]

        def export(module, inputs, names_in, names_out, file, dynamic=None):
            torch.onnx.export(module, inputs, str(out / file), opset_version=OPSET,
                              input_names=names_in, output_names=names_out,
                              dynamic_axes=dynamic or {}, do_constant_folding=True)

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the tracer's notes on the labels check
            export(Tokenize(ex_tok), (labels[:1],), ["labels"], ["tokens"], "tokenizer.onnx")
            export(ForecastFull(ex_tok, ex_world, uses_pose), (tokens[None, :hist], poses[None, :hist]),
                   ["tokens", "poses"], ["codes", "classes"], "forecast_full.onnx")
            state_names = [f"state_{i}" for i in range(len(init))]
            next_names = [f"next_state_{i}" for i in range(len(init))]
            dynamic = {}
            for i, (k, s) in enumerate(layout):
                if s is not None:  # K / V: (N, heads, n, head_dim), n dynamic
                    dynamic[state_names[i]] = {2: "frames"}
                    dynamic[next_names[i]] = {2: "frames_next"}
            # Trace with a full-window state, so that the slice to the last W frames is recorded.
            warm = world.init_state(1, hw)
            for t in range(hist):
                world.step(warm, tokens[t:t + 1], poses[t:t + 1] if uses_pose else None)
            warm_tensors = [warm.cache[k] if s is None else warm.cache[k][s] for k, s in layout]
            export(Step(ex_tok, ex_world, layout, uses_pose),
                   (tokens[hist:hist + 1], poses[hist:hist + 1], *warm_tensors),
                   ["token_frame", "pose", *state_names], ["codes", "classes", *next_names],
                   "step.onnx", dynamic)

    import onnx
    for f in ("tokenizer.onnx", "forecast_full.onnx", "step.onnx"):
        onnx.checker.check_model(str(out / f))
    save(out, manifest, "labels", labels.numpy())
    save(out, manifest, "tokens", tokens.numpy().astype(np.int64))
    save(out, manifest, "poses", poses.numpy().astype(np.float32))
    for i, t in enumerate(init):
        save(out, manifest, f"init_state_{i}", t.numpy().astype(np.float32))
    save(out, manifest, "ref_full_codes", full_codes.numpy().astype(np.int64))
    save(out, manifest, "ref_full_classes", full_classes.numpy())
    save(out, manifest, "ref_stream_codes", stream_codes.numpy().astype(np.int64))
    save(out, manifest, "ref_stream_classes", stream_classes.numpy())
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    if args.json:
        summary = {"out": str(out), "state_tensors": len(init), "layernorms_given_affine": fixed,
                   "opset": OPSET, "torch": torch.__version__, "onnx": onnx.__version__}
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    print(f"onnx_export: {out} ({len(init)} state tensors, {fixed} LayerNorms given weight 1 / bias 0)",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
