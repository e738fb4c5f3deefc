"""The PyTorch side of `occwm bench`: the reference executing the same weights on the same inputs
the way a PyTorch user (and OccWorld) would, timed per operation.

    PYTHONPATH=tools/python /usr/bin/python3 benchmarks/pytorch_bench.py \
        --export models/small --sequence S.occseq --threads 1 --reps 20 --warmup 3 --json out.json

Operations (the same as the runtime's, with the same inputs):
- observe: tokenise one frame (`OccTokenizer.tokenize`, batch 1).
- predict: forecast the next frame from a full history of `--history` frames (default: the
  model's attention window, 16): `forward_full` over the window, argmax codes of the last frame,
  `decode_tokens`, argmax classes. There is no streaming state in this path: every step
  recomputes the whole window, as OccWorld's inference does.
- rollout_step / rollout6: the autoregressive task: 6 such forecasts, each feeding its argmax
  codes back as the newest history frame (window slides), each decoded to classes.
- `--mode streaming`: the reference's own streaming path, `RoboOccWorld.step` with its
  StreamState (each causal conv's last inputs, each attention layer's K/V of the last W frames):
  predict = one step at steady state (its state kept, as the runtime's observe keeps its predict's
  step) + decode; rollout = k steps from a copy of the state, each feeding its codes back.
- A roboocc-geo export (with a geometry head, occwm.model.geo): a forecast is the last frame
  or the last `history` frames (a history-1 rollout: the last forecast) warped into the next grid
  (`warp_features`, `fuse_history`) and the head's
  argmax; a token-input head also gets the world model's forecast above, decoded. A token-free
  head needs no world model for its classes, so none runs (as the runtime's predict when no
  tokens are asked for).
- A roboocc-aligned export (occwm.model.aligned, no tokenizer): the streaming reference,
  `AlignedWorld.step` with its StreamState. observe: the new frame's one-hot codes (what its
  warp reads); predict: the last `history` observed frames warped into the next grid (the
  training cache's grid_sample warp, aligned_cache.warp_hist), pooled, one step from the
  steady state, argmax classes; rollout: k such steps from a copy of the state, each fusing the
  observed frames at its pose. The check output uses the exact warp (aligned_inputs), as the
  runtime.

Fairness (reported in the JSON `config`): eval mode, `torch.no_grad()`, `torch.set_num_threads`
= the runtime's thread count, inter-op threads 1, and the caller (`occwm bench`) removes
OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE from this process's environment only; this script records
whether they were set. A warm-up precedes every timed operation.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from occwm.export import load_export, load_export_geo
from occwm.model.geo import fuse_history, source_coords, warp_features
from occwm.train.data import read_scene


def percentiles(samples_ms):
    a = np.asarray(samples_ms, dtype=np.float64)
    return {"p50": float(np.percentile(a, 50)), "p90": float(np.percentile(a, 90)),
            "p99": float(np.percentile(a, 99)), "min": float(a.min()), "max": float(a.max()),
            "mean": float(a.mean()),
            "n": int(a.size)}


def timed(fn, warmup: int, reps: int):
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return percentiles(out)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--export", required=True, help="reference export dir (model.json + safetensors)")
    ap.add_argument("--sequence", required=True, help=".occseq file with >= history + 7 frames")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--history", type=int, default=0, help="history frames (0 = attention window)")
    ap.add_argument("--mode", choices=("full", "streaming"), default="full",
                    help="full: forward_full over the window each step; streaming: world.step")
    ap.add_argument("--check-out", default="",
                    help="write the reference outputs at the check point (predict frame H from "
                         "frames 0..H-1: codes int32 (h, w), classes uint8 (X, Y, Z)) here as "
                         "check_codes.bin / check_classes.bin")
    ap.add_argument("--json", default="", help="write the result here (default: stdout)")
    args = ap.parse_args(argv)

    torch.set_num_threads(args.threads)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass  # already set in this process
    if "aligned" in json.loads(Path(args.export, "model.json").read_text()).get("config", {}):
        return aligned_bench(args)
    tok, world, cfg = load_export(args.export)
    if world is None:
        raise SystemExit(f"{args.export}: tokenizer-only export, nothing to forecast with")
    tok.eval()
    world.eval()
    geo = load_export_geo(args.export)
    from occwm import sequence as occseq
    voxel = float(occseq.read_sequence(args.sequence).grid.voxel_size)
    hist = args.history or cfg.world_model.attn_window
    scene = read_scene(args.sequence)
    if len(scene) < hist + 7:
        raise SystemExit(f"{args.sequence}: {len(scene)} frames, need {hist + 7}")
    labels = torch.from_numpy(scene.observed[: hist + 7].astype(np.int64))
    poses = scene.observed_poses()[: hist + 6].unsqueeze(0)  # row t: frame t -> t+1
    uses_pose = cfg.world_model.uses_pose

    with torch.no_grad():
        tokens = tok.tokenize(labels[:hist])  # (hist, 30, 30) history of observed frames

        def observe():
            tok.tokenize(labels[hist:hist + 1])

        def forecast(tok_window, pose_window):
            logits = world.forward_full(tok_window.unsqueeze(0), pose_window if uses_pose else None)
            codes = logits[:, :, -1].argmax(1)  # (1, 30, 30)
            classes = tok.decode_tokens(codes).argmax(1).to(torch.uint8)
            return codes[0], classes

        def predict():
            forecast(tokens, poses[:, :hist])

        def rollout(k):
            window = tokens
            for i in range(k):
                codes, _ = forecast(window[-hist:], poses[:, i:i + hist])
                window = torch.cat([window, codes.unsqueeze(0)])

        check = {}
        ref_codes, ref_classes = forecast(tokens, poses[:, :hist])

        if args.mode == "streaming" and geo is None:
            from occwm.model.world_model import StreamState
            all_tokens = tok.tokenize(labels)  # (hist + 7, h, w)
            pose_rows = poses[0]  # (hist + 6, pose_dim)

            def step(state, frame_tokens, t):
                logits = world.step(state, frame_tokens[None], pose_rows[t:t + 1] if uses_pose else None)
                codes = logits.argmax(1)
                return codes[0], tok.decode_tokens(codes).argmax(1).to(torch.uint8)

            state = world.init_state(1, tuple(all_tokens.shape[1:]))
            for t in range(hist - 1):
                step(state, all_tokens[t], t)
            s_codes, s_classes = step(state, all_tokens[hist - 1], hist - 1)
            check = {"codes_agree": float((s_codes == ref_codes).double().mean()),
                     "classes_agree": float((s_classes == ref_classes).double().mean()),
                     "against": "PyTorch forward_full over the window"}
            cursor = {"t": hist}

            def predict():  # steady state: the K/V caches hold W frames from here on
                t = cursor["t"] % (hist + 6)
                step(state, all_tokens[t], t)
                cursor["t"] += 1

            def rollout(k):
                s = StreamState(frame=state.frame, cache=dict(state.cache))
                codes = all_tokens[hist]
                for i in range(k):
                    codes, _ = step(s, codes, hist + i)

        if geo is not None:
            dims = tuple(cfg.tokenizer.grid)

            # The head's sources: the observed frames of its history, newest first (a rollout of a
            # history head fuses them at every pose; a history-1 head feeds its forecast back).
            observed = [(scene.observed[t], t) for t in range(hist - 1, max(-1, hist - 1 - geo.cfg.history), -1)]

            def geo_forecast(sources, t_to, token_class=None):
                feats = [warp_features(lab, source_coords(scene.observed_grid_to_world[t], scene.observed_grid_to_world[t_to],
                                                          dims, voxel)) for lab, t in sources]
                code, soft, off = fuse_history(feats)
                tc = None if token_class is None else token_class.long()
                return geo(code[None], soft[None], off[None], tc).argmax(1)[0].to(torch.uint8).numpy()

            def predict():
                tc = forecast(tokens, poses[:, :hist])[1] if geo.cfg.token_input else None
                geo_forecast(observed, hist, tc)

            def rollout(k):
                window, sources = tokens, observed
                for i in range(k):
                    tc = None
                    if geo.cfg.token_input:
                        codes, tc = forecast(window[-hist:], poses[:, i:i + hist])
                        window = torch.cat([window, codes.unsqueeze(0)])
                    out = geo_forecast(sources, hist + i, tc)
                    if geo.cfg.rollout_feedback:
                        sources = [(out, hist + i)]

        if args.check_out:  # what the runtime's first predict must reproduce
            if geo is None:
                Path(args.check_out, "check_codes.bin").write_bytes(ref_codes.numpy().astype(np.int32).tobytes())
                Path(args.check_out, "check_classes.bin").write_bytes(ref_classes[0].numpy().tobytes())
            else:
                tc = forecast(tokens, poses[:, :hist])[1] if geo.cfg.token_input else None
                Path(args.check_out, "check_classes.bin").write_bytes(geo_forecast(observed, hist, tc).tobytes())

        result = timings(observe, predict, rollout, args)
    if check:
        result["check"] = check
    result["config"] = {
        **engine_config(),
        "history": hist, "eval_mode": True, "no_grad": True, "mode": args.mode,
        "path": ("RoboOccWorld.step with its StreamState" if args.mode == "streaming" and geo is None
                 else "forward_full over the window each step"),
        "preset": cfg.name,
        "variant": cfg.variant if geo is not None else cfg.world_model.variant,
    }
    return emit(result, args)


def aligned_bench(args) -> dict:
    """The roboocc-aligned export's streaming reference (module docstring)."""
    from occwm.export_aligned import load_export as load_aligned
    from occwm.model.aligned_inputs import history_inputs, pool_xy
    from occwm.model.pose import encode_pose
    from occwm.model.world_model import StreamState
    from occwm.train.aligned_cache import one_hot_codes, warp_hist
    model = load_aligned(args.export).eval()
    a = model.acfg
    hist = args.history or model.cfg.attn_window
    scene = read_scene(args.sequence)
    if len(scene) < hist + 7:
        raise SystemExit(f"{args.sequence}: {len(scene)} frames, need {hist + 7}")
    obs, g, c = scene.observed, scene.observed_grid_to_world, scene.observed_cam_to_world
    dims, k = tuple(obs.shape[1:]), a.num_classes

    def pose(t_from, t_to):
        return encode_pose(torch.from_numpy(c[t_from]), torch.from_numpy(c[t_to]),
                           torch.from_numpy(g[t_from]), torch.from_numpy(g[t_to])).float()[None]

    def sources(t):  # the last `history` observed frames up to t, newest first
        return list(range(t, max(-1, t - a.history), -1))

    with torch.no_grad():
        onehots = [one_hot_codes(obs[i], k) for i in range(hist + 7)]

        def fast_inputs(src, t_to):
            acc, newest = None, None
            for i in src:
                h = warp_hist(onehots[i], g[i], g[t_to], dims, scene.voxel_size)
                acc = h.double() if acc is None else acc + h.double()
                newest = h if newest is None else newest
            vote = (acc / len(src)).float()
            return torch.cat([pool_xy(vote), pool_xy(newest)], 0)[None], vote[:k][None]

        def exact_inputs(src, t_to):
            pooled, vote = history_inputs([(obs[i], g[i]) for i in src], g[t_to], scene.voxel_size, k)
            return pooled[None], vote[None]

        def run_steps(inputs, last):
            """State after the committed steps 0..last-1, and the forecast of step `last`."""
            state = model.init_state(1)
            for t in range(last):
                model.step(state, *inputs(sources(t), t + 1), pose(t, t + 1))
            return state

        state = run_steps(fast_inputs, hist - 1)

        def observe():
            one_hot_codes(obs[hist], k)

        def forecast(s, t_from, t_to):
            logits = model.step(s, *fast_inputs(sources(hist - 1), t_to), pose(t_from, t_to))
            return logits[0].argmax(0).to(torch.uint8)

        def predict():  # speculative, from the steady state (the observe commits it)
            forecast(StreamState(frame=state.frame, cache=dict(state.cache)), hist - 1, hist)

        def rollout(n):
            s = StreamState(frame=state.frame, cache=dict(state.cache))
            for i in range(n):
                forecast(s, hist - 1 + i, hist + i)

        if args.check_out:  # what the runtime's first predict must reproduce (exact warp)
            st = run_steps(exact_inputs, hist - 1)
            logits = model.step(st, *exact_inputs(sources(hist - 1), hist), pose(hist - 1, hist))
            Path(args.check_out, "check_classes.bin").write_bytes(
                logits[0].argmax(0).to(torch.uint8).numpy().tobytes())

        result = timings(observe, predict, rollout, args)
    result["config"] = {
        **engine_config(),
        "history": hist, "eval_mode": True, "no_grad": True, "mode": "streaming",
        "path": "AlignedWorld.step with its StreamState; grid_sample history warp",
        "preset": json.loads(Path(args.export, "model.json").read_text())["preset"],
        "variant": "roboocc-aligned",
    }
    return emit(result, args)


def timings(observe, predict, rollout, args) -> dict:
    """The four timed operations, each after its warm-up (rollout6: a third of the reps)."""
    return {
        "observe_ms": timed(observe, args.warmup, args.reps),
        "predict_ms": timed(predict, args.warmup, args.reps),
        "rollout_step_ms": timed(lambda: rollout(1), args.warmup, args.reps),
        "rollout6_ms": timed(lambda: rollout(6), max(1, args.warmup // 2), max(3, args.reps // 3)),
    }


def engine_config() -> dict:
    """What every result's `config` records of this process: versions, threads, BLAS, env."""
    return {
        "torch": torch.__version__, "python": platform.python_version(),
        "threads": torch.get_num_threads(), "interop_threads": torch.get_num_interop_threads(),
        "openblas_env_unset": not any(k in os.environ for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")),
        "blas": _blas_info(),
    }


def emit(result: dict, args) -> dict:
    text = json.dumps(result, indent=2, sort_keys=True)
    if args.json:
        Path(args.json).write_text(text + "\n")
    else:
        print(text)
    return result


def _blas_info() -> str:
    """The BLAS library this process actually mapped (Debian's torch goes through libblas.so.3)."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:  # not Linux
        return "unknown"
    libs = sorted({line.split()[-1] for line in maps.splitlines() if "blas" in line.split()[-1]})
    return ", ".join(libs) or "none mapped"


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
