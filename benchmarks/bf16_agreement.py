"""How far bf16 sessions drift from fp32 ones on the same stream: token and class agreement.

For every scene of a split, an fp32 and a bf16 runtime session (the C++ runtime's Python
binding) observe the same frames; after `--warmup` frames each predicts the next frame at its
pose (next-state) and, every `--rollout-every` frames, rolls out 6 steps (autoregressive). The
fraction of equal world-model codes and of equal voxel classes is reported per task as JSON on
stdout. The IoU / mIoU cost is measured by `occwm eval` itself (OCCWM_PRECISION=bf16); see
docs/benchmarks.md "bf16".

    PYTHONPATH=tools/python:build/python /usr/bin/python3 benchmarks/bf16_agreement.py \
        --model models/roboocc-small.occwm --data data/mini/val
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from occwm import sequence as occseq
from occwm import runtime


def pose(frame):
    return (np.asarray(frame.cam_to_world, dtype=np.float64).reshape(4, 4),
            np.asarray(frame.grid_to_world, dtype=np.float64).reshape(4, 4))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--data", required=True, help="a directory of .occseq files (e.g. data/mini/val)")
    ap.add_argument("--warmup", type=int, default=16, help="frames observed before the first forecast")
    ap.add_argument("--frames", type=int, default=48, help="frames per scene used (from the start)")
    ap.add_argument("--rollout-every", type=int, default=8)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)

    model = runtime.Model.load(args.model)
    files = sorted(Path(args.data).glob("*.occseq"))
    if not files:
        print(f"bf16_agreement: no .occseq files in {args.data}", file=sys.stderr)
        return 2
    tally = {t: {"codes_same": 0, "codes": 0, "classes_same": 0, "classes": 0, "forecasts": 0}
             for t in ("next", "autoregressive")}

    def add(task, a, b):
        (la, ta), (lb, tb) = a, b
        t = tally[task]
        t["codes_same"] += int(np.count_nonzero(ta == tb))
        t["codes"] += ta.size
        t["classes_same"] += int(np.count_nonzero(la == lb))
        t["classes"] += la.size
        t["forecasts"] += la.shape[0] if la.ndim == 4 else 1

    for f in files:
        seq = occseq.read_sequence(f)
        frames = seq.frames[: args.frames]
        sessions = [runtime.Session(model, threads=args.threads, max_rollout=6, precision=p)
                    for p in ("fp32", "bf16")]
        if sessions[1].precision != "bf16":
            print("bf16_agreement: the runtime did not open a bf16 session", file=sys.stderr)
            return 2
        for i, fr in enumerate(frames):
            if i >= args.warmup:
                add("next", *(s.predict(pose(fr), tokens=True) for s in sessions))
                if (i - args.warmup) % args.rollout_every == 0 and i + 6 <= len(frames):
                    future = [pose(g) for g in frames[i:i + 6]]
                    add("autoregressive", *(s.rollout(future, tokens=True) for s in sessions))
            for s in sessions:
                s.observe(fr.labels, pose(fr))
        print(f"bf16_agreement: {f.name} done", file=sys.stderr)

    out = {"model": args.model, "data": args.data, "scenes": len(files), "warmup": args.warmup,
           "frames": args.frames, "isa": sessions[1].isa}
    for task, t in tally.items():
        out[task] = {"forecasts": t["forecasts"],
                     "codes_agree": t["codes_same"] / max(1, t["codes"]),
                     "classes_agree": t["classes_same"] / max(1, t["classes"])}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
