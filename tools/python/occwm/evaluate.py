"""Evaluate trained models: next-state, autoregressive, reconstruction; tables like the paper's.

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.evaluate --data DIR --tokenizer T \
        --world W [--world NAME=W2 ...] --task next|autoregressive|recon [--sliding] [--json out.json]
    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.evaluate --backend runtime --data DIR \
        --model M.occwm [--model NAME=M2.occwm ...] --task next|autoregressive|recon [--sliding]

--backend runtime runs .occwm models through the C++ runtime's Python binding (occwm.runtime,
built into build/python) under the same protocols and metrics (occwm/evaluate_runtime.py); its
numbers equal `occwm eval --model` (tests/python/test_binding.py checks it).

Protocols (docs/metrics.md, identical to `occwm eval`):
- next: the first 17 frames of each val scene; 16 teacher-forced forecasts (frame t+1 from
  the observed frames <= t and the pose of t+1), in one forward pass over the 16 input frames.
- autoregressive: the first 6 observed frames, then 6 steps; each step's predicted tokens
  (argmax codes) are fed back directly as the next input frame, as OccWorld does (no
  decode-then-re-encode), with the pose of the frame it forecasts. Runs through the streaming
  path (RoboOccWorld.step), the runtime's blueprint.
- recon: tokenizer encode -> nearest code -> decode on every frame of every val scene.
What a method is fed is each frame's observation channel (sequence format 1.2: the observed
labels and the believed poses, the pose of the frame to forecast included; the ground truth where
a frame has none, so files without one are evaluated as before); forecasts are scored against the
ground-truth labels, as `occwm eval` does (occwm.protocol).
Forecast tokens are decoded by the tokenizer and argmax'd to classes 0..11 (never 255: the
fill rule of docs/metrics.md). Input tokens come from the same tokenizer; 'recon' reconstructs
the ground truth of the target frames.

--region: whole (every voxel the ground truth knows), view (inside the target frame's in-view
mask), unseen (the target voxels no observed history frame of the window knows, each history
frame's observation warped into the target grid through the true grid poses; in autoregressive
rollouts the fed-back forecasts are not history; next and autoregressive only), dynamic (the
target voxels where a person is in the target's ground truth or was in an observed history
frame's ground truth, warped the same way; next and autoregressive only).

--sliding: instead of only the first window of each scene, every window on a stride over all
frames (next: 17-frame windows every 16 frames, so each frame after the first is forecast once;
autoregressive: 12-frame windows every 12 frames), for lower-variance numbers. The baselines
are scored on exactly the same windows: the windows are written as .occseq files and
`occwm eval --baseline` runs on them.

Metrics: occwm.metrics (a confusion matrix accumulated over the whole set, voxels with unknown
ground truth excluded, absent classes null and left out of the mIoU; identical to the C++
tool). Autoregressive: per-step scores from each step's pooled counts, the average = mean of the
6 per-step values (per class: over the steps where it is present), plus `pooled`.

Tables (markdown on stdout): Table 1 (per-class IoU, IoU, mIoU; rows: the tokenizer's
reconstruction of the same target frames, the baselines, every --world), Table 2
(IoU / mIoU of steps 1-6 and the average), Table 4 (the variants' CCSA / HSTA grid, when
several --world are given). The baselines (--baselines, default copy-last, pose-warp,
history-vote; also motion, the people-motion baseline) come from the C++ `occwm eval --baseline ... --json` (--occwm-bin, env OCCWM_BIN,
default build/tools/cli/occwm), or with --baseline-impl python from their Python twins in
occwm.protocol (the same labels, so the same scores).

JSON (--json FILE): the first world model's result at the top level with the C++ tool's keys
(task, region, method, units, scenes, frames_evaluated, voxels, iou, miou, per_class_iou,
absent_classes; autoregressive: steps, pooled, average), and every row under "methods".
--save-pred DIR writes the next-state forecasts as .occseq (DIR/<method>/) beside the evaluated
ground truth (DIR/gt/), so `occwm eval --pred DIR/<method> --data DIR/gt` scores them in C++.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np
import torch

from occwm import metrics
from occwm import protocol
from occwm import sequence as occseq
from occwm.classes import NUM_CLASSES, SEMANTIC_NAMES
from occwm.model.tokenizer import OccTokenizer
from occwm.model.world_model import RoboOccWorld
from occwm.train.common import load_model_file
from occwm.train.data import Scene, read_scene, split_files

NEXT_FRAMES = 17  # 1 + 16 forecasts
AR_CONTEXT, AR_STEPS = 6, 6
BASELINES = ("copy-last", "pose-warp", "history-vote", "motion")  # the choices, in table order
DEFAULT_BASELINES = ("copy-last", "pose-warp", "history-vote")
REPO_ROOT = Path(__file__).resolve().parents[3]


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# Models


def load_tokenizer(path, device):
    mf = load_model_file(path, "tokenizer")
    model = OccTokenizer(mf["config"].tokenizer)
    model.load_state_dict(mf["state_dict"])
    return model.to(device).eval(), mf


def load_world(path, device):
    mf = load_model_file(path, "world_model")
    model = RoboOccWorld(mf["config"].world_model)
    model.load_state_dict(mf["state_dict"])
    return model.to(device).eval(), mf


@torch.no_grad()
def tokenize(tok: OccTokenizer, labels: np.ndarray, device, batch: int = 16) -> torch.Tensor:
    x = torch.from_numpy(labels)
    return torch.cat([tok.tokenize(x[i:i + batch].to(device)) for i in range(0, len(x), batch)])


@torch.no_grad()
def decode_classes(tok: OccTokenizer, tokens: torch.Tensor, batch: int = 8) -> np.ndarray:
    """(T, H, W) token indices -> (T, X, Y, Z) uint8 classes 0..11."""
    out = [tok.decode_tokens(tokens[i:i + batch]).argmax(1).to(torch.uint8).cpu() for i in range(0, len(tokens), batch)]
    return torch.cat(out).numpy()


# ---------------------------------------------------------------------------------------------
# Evaluation units: whole scenes or sliding windows


@dataclass
class Unit:
    """Frames start .. start+length-1 of a scene, evaluated with the task's protocol."""

    scene: Scene
    start: int
    length: int
    sliding: bool

    @property
    def uid(self) -> str:
        return f"{self.scene.scene_id}@{self.start:04d}" if self.sliding else self.scene.scene_id


def units_classes(units) -> int:
    """The class count the units are scored with: the largest of their scenes' class tables."""
    return max([u.scene.classes for u in units], default=NUM_CLASSES)


def make_units(scenes: List[Scene], need: int, sliding: bool, stride: int) -> List[Unit]:
    units = []
    for s in scenes:
        if len(s) < need:
            raise SystemExit(f"{s.path}: {len(s)} frames, the protocol needs {need}")
        starts = range(0, len(s) - need + 1, stride) if sliding else [0]
        units += [Unit(s, st, need, sliding) for st in starts]
    return units


def region_mask(unit: Unit, frame: int, region: str, history_end: Optional[int] = None,
                cache: Optional[dict] = None):
    """The voxels frame `frame` (a scene position) is scored on (occwm.protocol.region_mask). For
    regions unseen and dynamic the observed history is the unit's frames before history_end (default: every
    frame before `frame`, teacher forcing; autoregressive: the end of the context)."""
    end = frame if history_end is None else history_end
    return protocol.region_mask(unit.scene, frame, region, range(unit.start, end), cache)


def write_units(units: List[Unit], out_dir: Path) -> None:
    """The evaluated ground truth as .occseq files: the scene file itself (a symlink) for whole
    scenes, a new file holding the window's frames for sliding windows."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for u in units:
        target = out_dir / f"{u.uid}{occseq.EXTENSION}"
        if not u.sliding:
            os.symlink(u.scene.path.resolve(), target)
            continue
        seq = occseq.read_sequence(u.scene.path)
        seq.scene_id = u.uid
        seq.frames = seq.frames[u.start:u.start + u.length]
        occseq.write_sequence(target, seq, zstd_level=1)


# ---------------------------------------------------------------------------------------------
# Protocols


@torch.no_grad()
def eval_next(tok, worlds: Dict[str, RoboOccWorld], units: List[Unit], region: str, device,
              pred_dir: Optional[Path] = None) -> Dict[str, metrics.Confusion]:
    """16 teacher-forced forecasts per unit; also the tokenizer's reconstruction ('recon') of the
    same 16 target frames, the cap on what a forecast through these tokens can reach."""
    classes = units_classes(units)
    conf = {name: metrics.Confusion(classes) for name in ["recon", *worlds]}
    t0 = time.perf_counter()
    for n, u in enumerate(units):
        sl = slice(u.start, u.start + u.length)
        labels = u.scene.labels[sl]  # ground truth: scored against, and 'recon'
        observed = u.scene.observed[sl]  # what the models are fed
        tokens = tokenize(tok, observed, device)  # (17, 30, 30)
        # (16, 18): t -> t+1, the believed poses (the target's included)
        poses = u.scene.observed_poses()[u.start:u.start + u.length - 1].to(device)
        gt = labels[1:]
        masks = [region_mask(u, u.start + 1 + t, region) for t in range(len(gt))]
        gt_tokens = tokens[1:] if u.scene.observed is u.scene.labels else tokenize(tok, gt, device)
        outputs = {"recon": decode_classes(tok, gt_tokens)}
        for name, w in worlds.items():
            logits = w(tokens[None, :-1], poses[None])  # (1, 512, 16, 30, 30)
            outputs[name] = decode_classes(tok, logits.argmax(1)[0])
        for name, pred in outputs.items():
            for t in range(len(gt)):
                conf[name].add(gt[t], pred[t], masks[t])
        if pred_dir is not None:
            for name in worlds:
                write_forecast(pred_dir / safe_name(name), u, outputs[name])
        log(f"eval next: {n + 1}/{len(units)} ({time.perf_counter() - t0:.0f} s)")
    return conf


def write_forecast(d: Path, u: Unit, pred: np.ndarray) -> None:
    """Forecast frames 1..16 of the unit as a sequence the C++ `occwm eval --pred` can score."""
    d.mkdir(parents=True, exist_ok=True)
    seq = occseq.read_sequence(u.scene.path)
    seq.scene_id = u.uid
    frames = seq.frames[u.start + 1:u.start + u.length]
    for f, p in zip(frames, pred):
        f.labels, f.in_view = p, None
        # A forecast carries no observation channel (as `occwm predict`'s); it keeps the frame's
        # time and the class table (so a people file's forecast is 1.2 and scored with person).
        f.observed = f.observed_cam_to_world = f.observed_grid_to_world = None
    seq.frames = frames
    occseq.write_sequence(d / f"{u.uid}{occseq.EXTENSION}", seq, zstd_level=1)


@torch.no_grad()
def eval_autoregressive(tok, worlds: Dict[str, RoboOccWorld], units: List[Unit], region: str,
                        device) -> Dict[str, List[metrics.Confusion]]:
    classes = units_classes(units)
    conf = {name: [metrics.Confusion(classes) for _ in range(AR_STEPS)] for name in worlds}
    t0 = time.perf_counter()
    for n, u in enumerate(units):
        labels = u.scene.labels[u.start:u.start + u.length]
        ctx_tokens = tokenize(tok, u.scene.observed[u.start:u.start + AR_CONTEXT], device)
        # row f: frame f -> f+1, the believed poses
        poses = u.scene.observed_poses()[u.start:u.start + u.length - 1].to(device)
        masks = [region_mask(u, u.start + AR_CONTEXT + s, region, u.start + AR_CONTEXT)
                 for s in range(AR_STEPS)]
        for name, w in worlds.items():
            state = w.init_state(1, tuple(ctx_tokens.shape[-2:]), device=device)
            for t in range(AR_CONTEXT):
                logits = w.step(state, ctx_tokens[t][None], poses[t][None])
            preds = []
            for s in range(AR_STEPS):  # logits forecast frame AR_CONTEXT + s
                pred = logits.argmax(1)  # (1, 30, 30): fed back as is (argmax codes)
                preds.append(pred[0])
                if s + 1 < AR_STEPS:
                    logits = w.step(state, pred, poses[AR_CONTEXT + s][None])
            classes = decode_classes(tok, torch.stack(preds))
            for s in range(AR_STEPS):
                conf[name][s].add(labels[AR_CONTEXT + s], classes[s], masks[s])
        log(f"eval autoregressive: {n + 1}/{len(units)} ({time.perf_counter() - t0:.0f} s)")
    return conf


@torch.no_grad()
def eval_recon(tok, scenes: List[Scene], region: str, device) -> metrics.Confusion:
    conf = metrics.Confusion(max([s.classes for s in scenes], default=NUM_CLASSES))
    t0 = time.perf_counter()
    for n, s in enumerate(scenes):
        pred = decode_classes(tok, tokenize(tok, s.labels, device))
        unit = Unit(s, 0, len(s), False)
        for t in range(len(s)):
            conf.add(s.labels[t], pred[t], region_mask(unit, t, region))
        log(f"eval recon: {n + 1}/{len(scenes)} scenes ({time.perf_counter() - t0:.0f} s)")
    return conf


# ---------------------------------------------------------------------------------------------
# Results (the C++ tool's JSON keys) and baselines


def scores_dict(conf: metrics.Confusion) -> dict:
    s = metrics.score(conf).as_dict(percent=True)
    return {"iou": s["iou"], "miou": s["miou"], "per_class_iou": s["per_class_iou"], "voxels": s["voxels"]}


def class_order(names) -> list:
    """Class names in class order: the standard table's, then any others (person) as given."""
    names = list(names)
    return [n for n in SEMANTIC_NAMES if n in names] + [n for n in names if n not in SEMANTIC_NAMES]


def absent(per_class: dict) -> list:
    return [n for n in class_order(per_class) if per_class.get(n) is None]


def _mean(values) -> Optional[float]:
    v = [x for x in values if x is not None and not math.isnan(x)]
    return sum(v) / len(v) if v else None


def next_result(conf, task, method, region, n_scenes, n_frames) -> dict:
    s = scores_dict(conf)
    return {"task": task, "region": region, "method": method, "units": "percent", "scenes": n_scenes,
            "frames_evaluated": n_frames, **s, "absent_classes": absent(s["per_class_iou"])}


def ar_result(confs, method, region, n_scenes) -> dict:
    steps = [{"step": i + 1, **scores_dict(c)} for i, c in enumerate(confs)]
    pooled_conf = metrics.Confusion()
    for c in confs:
        pooled_conf.merge(c)
    pooled = scores_dict(pooled_conf)
    per_class = {n: _mean([st["per_class_iou"].get(n) for st in steps]) for n in pooled["per_class_iou"]}
    return {"task": "autoregressive", "region": region, "method": method, "units": "percent",
            "scenes": n_scenes, "frames_evaluated": n_scenes * len(confs), "voxels": pooled["voxels"],
            "iou": _mean([st["iou"] for st in steps]), "miou": _mean([st["miou"] for st in steps]),
            "per_class_iou": per_class, "absent_classes": absent(per_class), "steps": steps,
            "pooled": {k: pooled[k] for k in ("iou", "miou", "per_class_iou")},
            "average": "mean of the per-step scores over the steps"}


def occwm_bin(arg: str) -> Path:
    if arg:
        return Path(arg)
    if os.environ.get("OCCWM_BIN"):
        return Path(os.environ["OCCWM_BIN"])
    return REPO_ROOT / "build" / "tools" / "cli" / "occwm"


def python_baselines(names: List[str], task: str, units: List[Unit], region: str) -> Dict[str, dict]:
    """The baselines' rows from their Python twins (occwm.protocol) on the same units."""
    spec = protocol.SPECS[task]
    cache: dict = {}  # the unseen / dynamic masks, shared by the baselines
    rows = {}
    for name in names:
        steps = [metrics.Confusion() for _ in range(spec.steps)]
        for u in units:
            res = protocol.evaluate_window(protocol.baseline(name), u.scene, u.start, spec, (region,), cache)
            for c, d in zip(steps, res[region]):
                c.merge(d)
        if task == "next":
            pooled = metrics.Confusion()
            for c in steps:
                pooled.merge(c)
            rows[name] = next_result(pooled, task, name, region, len(units), len(units) * spec.steps)
        else:
            rows[name] = ar_result(steps, name, region, len(units))
        log(f"baseline {name} (python): {len(units)} units")
    return rows


def run_baseline(binary: Path, name: str, task: str, gt_dir: Path, region: str, threads: int) -> dict:
    cmd = [str(binary), "eval", "--baseline", name, "--task", task, "--data", str(gt_dir),
           "--region", region, "--json", "--threads", str(threads)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return json.loads(r.stdout)


# ---------------------------------------------------------------------------------------------
# Markdown tables


def fmt(v) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f}"


def table1(rows: Dict[str, dict]) -> str:
    names = class_order(dict.fromkeys(n for r in rows.values() for n in r["per_class_iou"]))
    names = names or list(SEMANTIC_NAMES)
    head = "| Method | " + " | ".join(names) + " | IoU | mIoU |"
    sep = "|---|" + "---:|" * (len(names) + 2)
    lines = [head, sep]
    for name, r in rows.items():
        cells = [fmt(r["per_class_iou"].get(n)) for n in names] + [fmt(r["iou"]), fmt(r["miou"])]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table2(rows: Dict[str, dict]) -> str:
    head = "| Method | " + " | ".join(f"Step {i} IoU | Step {i} mIoU" for i in range(1, AR_STEPS + 1)) + " | Avg IoU | Avg mIoU |"
    sep = "|---|" + "---:|" * (2 * AR_STEPS + 2)
    lines = [head, sep]
    for name, r in rows.items():
        cells = []
        for st in r["steps"]:
            cells += [fmt(st["iou"]), fmt(st["miou"])]
        lines.append(f"| {name} | " + " | ".join(cells + [fmt(r["iou"]), fmt(r["miou"])]) + " |")
    return "\n".join(lines)


def table4(rows: Dict[str, dict], variants: Dict[str, str], task: str) -> str:
    from occwm.model.config import VARIANTS
    what = "average of steps 1-6" if task == "autoregressive" else "next-state"
    lines = [f"Ablation ({what}):", "", "| Model | Variant | CCSA | HSTA | IoU | mIoU |", "|---|---|:-:|:-:|---:|---:|"]
    for name, variant in variants.items():
        hsta, ccsa = VARIANTS[variant]
        r = rows[name]
        lines.append(f"| {name} | {variant} | {'yes' if ccsa else '-'} | {'yes' if hsta else '-'} | "
                     f"{fmt(r['iou'])} | {fmt(r['miou'])} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------


def safe_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def parse_worlds(specs: List[str]) -> Dict[str, str]:
    """['W', 'name=W2'] -> {name: path}; an unnamed model is named after its variant."""
    out = {}
    for spec in specs:
        name, _, path = spec.rpartition("=") if "=" in spec else ("", "", spec)
        if not name:
            name = load_model_file(path, "world_model")["config"].world_model.variant
        if name in out:
            raise SystemExit(f"--world name {name!r} given twice: name them NAME=PATH")
        out[name] = path
    return out


def parse_runtime_models(specs: List[str]) -> Dict[str, str]:
    """['M.occwm', 'name=M2.occwm'] -> {name: path}; an unnamed model is named after its file."""
    out = {}
    for spec in specs:
        name, _, path = spec.rpartition("=") if "=" in spec else ("", "", spec)
        name = name or Path(path).stem
        if name in out:
            raise SystemExit(f"--model name {name!r} given twice: name them NAME=PATH")
        if not Path(path).is_file():
            raise SystemExit(f"--model {path}: no such file")
        out[name] = path
    return out


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--data", required=True, help="synth output dir (DIR/<split>/) or a dir of .occseq")
    p.add_argument("--split", default="val")
    p.add_argument("--backend", choices=["pytorch", "runtime"], default="pytorch",
                   help="pytorch: the reference (--tokenizer, --world); runtime: the C++ runtime through "
                        "its Python binding (--model)")
    p.add_argument("--tokenizer", default="", help="tokenizer.pt (stage 1 model file; backend pytorch)")
    p.add_argument("--world", action="append", default=[], help="world.pt, or NAME=world.pt; repeatable (backend pytorch)")
    p.add_argument("--model", action="append", default=[],
                   help="a .occwm model file, or NAME=file.occwm; repeatable (backend runtime)")
    p.add_argument("--task", choices=["next", "autoregressive", "recon"], default="next")
    p.add_argument("--sliding", action="store_true", help="every window on a stride, not only the first")
    p.add_argument("--stride", type=int, default=0, help="window stride with --sliding (0: 16 next, 12 autoregressive)")
    p.add_argument("--region", choices=list(protocol.REGIONS), default="whole",
                   help="unseen: voxels no observed history frame knows; dynamic: where a person is "
                        "or was in the history's ground truth (both next / autoregressive)")
    p.add_argument("--max-scenes", type=int, default=0, help="only the first N scenes (0 = all)")
    p.add_argument("--json", default="", help="write the results as JSON to this file ('-' = stdout)")
    p.add_argument("--markdown", default="", help="also write the tables to this file")
    p.add_argument("--occwm-bin", default="", help="C++ CLI for the baselines (default $OCCWM_BIN or build/tools/cli/occwm)")
    p.add_argument("--no-baselines", action="store_true", help="skip the baselines")
    p.add_argument("--baselines", default=",".join(DEFAULT_BASELINES),
                   help=f"comma-separated baselines to score beside the models (of {', '.join(BASELINES)})")
    p.add_argument("--baseline-impl", choices=["cpp", "python"], default="cpp",
                   help="cpp: `occwm eval --baseline` on the evaluated frames; python: occwm.protocol")
    p.add_argument("--save-pred", default="", help="write next-state forecasts + ground truth here (see above)")
    p.add_argument("--device", default="auto")
    p.add_argument("--threads", type=int, default=1, help="torch threads (and C++ threads for the baselines)")
    a = p.parse_args(argv)
    baselines = [b for b in a.baselines.split(",") if b] if not a.no_baselines else []
    for b in baselines:
        if b not in BASELINES:
            p.error(f"--baselines: unknown baseline {b!r} (choices: {', '.join(BASELINES)})")
    if a.task == "recon" and a.region in protocol.HISTORY_REGIONS:
        p.error(f"--region {a.region} needs a forecasting protocol's history (--task next or autoregressive)")

    torch.set_num_threads(max(1, a.threads))
    device = torch.device("cuda" if a.device == "auto" and torch.cuda.is_available() else
                          ("cpu" if a.device == "auto" else a.device))
    runtime_models: Dict[str, object] = {}
    world_paths: Dict[str, str] = {}
    worlds, variants = {}, {}
    if a.backend == "runtime":
        if a.world or a.tokenizer:
            p.error("--backend runtime takes --model FILE.occwm, not --tokenizer / --world")
        if not a.model:
            p.error("--backend runtime needs at least one --model")
        from occwm import runtime
        world_paths = parse_runtime_models(a.model)
        runtime_models = {name: runtime.Model.load(path) for name, path in world_paths.items()}
        if a.task != "recon":
            for name, m in runtime_models.items():
                if not m.has_world_model:
                    raise SystemExit(f"{world_paths[name]}: the model has no world model to forecast with")
    else:
        if a.model:
            p.error("--model is for --backend runtime (the pytorch backend takes --tokenizer / --world)")
        if not a.tokenizer:
            p.error("--backend pytorch needs --tokenizer")
        if a.task != "recon" and not a.world:
            p.error(f"--task {a.task} needs at least one --world")
        tok, tok_mf = load_tokenizer(a.tokenizer, device)
        world_paths = parse_worlds(a.world)
        for name, path in world_paths.items():
            w, mf = load_world(path, device)
            if mf.get("tokenizer_hash") != tok_mf["hash"]:
                raise SystemExit(f"{path} was trained on the tokens of another tokenizer than {a.tokenizer}")
            worlds[name], variants[name] = w, mf["config"].world_model.variant

    files = split_files(a.data, a.split, a.max_scenes)
    scenes = [read_scene(f) for f in files]
    if a.task == "recon":
        if runtime_models:
            from occwm import evaluate_runtime as er
            conf = er.eval_recon(runtime, next(iter(runtime_models.values())),
                                 [Unit(s, 0, len(s), False) for s in scenes], region_mask, a.region, a.threads, log)
        else:
            conf = eval_recon(tok, scenes, a.region, device)
        res = next_result(conf, "recon", "tokenizer", a.region, len(scenes), sum(len(s) for s in scenes))
        rows = {"tokenizer (recon)": res}
        out = {**res, "methods": {"tokenizer": res}}
        md = f"Task: recon (tokenizer encode -> decode), {len(scenes)} scenes, {res['frames_evaluated']} frames. Percent.\n\n" + table1(rows)
    else:
        need = NEXT_FRAMES if a.task == "next" else AR_CONTEXT + AR_STEPS
        stride = a.stride or (NEXT_FRAMES - 1 if a.task == "next" else need)
        units = make_units(scenes, need, a.sliding, stride)
        tmp = Path(tempfile.mkdtemp(prefix="occwm-eval-"))
        try:
            pred_dir = Path(a.save_pred) if a.save_pred and a.task == "next" else None
            gt_dir = (pred_dir / "gt") if pred_dir else (tmp / "gt")
            if pred_dir and gt_dir.exists():
                shutil.rmtree(gt_dir)
            need_gt_files = pred_dir is not None or (baselines and a.baseline_impl == "cpp")
            if need_gt_files:
                write_units(units, gt_dir)
            rows: Dict[str, dict] = {}
            if runtime_models and pred_dir is not None:
                raise SystemExit("--save-pred is for the pytorch backend (the C++ CLI writes the runtime's forecasts)")
            if runtime_models:
                from occwm import evaluate_runtime as er
            if a.task == "next":
                conf = (er.eval_next(runtime, runtime_models, units, region_mask, a.region, a.threads, log)
                        if runtime_models else eval_next(tok, worlds, units, a.region, device, pred_dir))
                n_frames = len(units) * (NEXT_FRAMES - 1)
                for name, c in conf.items():
                    rows[name] = next_result(c, "next", name, a.region, len(units), n_frames)
            else:
                confs = (er.eval_autoregressive(runtime, runtime_models, units, region_mask, a.region, a.threads, log)
                         if runtime_models else eval_autoregressive(tok, worlds, units, a.region, device))
                for name, cs in confs.items():
                    rows[name] = ar_result(cs, name, a.region, len(units))
            if baselines and a.baseline_impl == "python":
                rows.update(python_baselines(baselines, a.task, units, a.region))
            elif baselines:
                binary = occwm_bin(a.occwm_bin)
                if not binary.is_file():
                    raise SystemExit(f"C++ CLI not found at {binary}: build it, set OCCWM_BIN or pass --no-baselines")
                for b in baselines:
                    rows[b] = run_baseline(binary, b, a.task, gt_dir, a.region, a.threads)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        methods = list(runtime_models or worlds)
        first = methods[0]
        order = (["recon"] if "recon" in rows else []) + [b for b in BASELINES if b in rows] + methods
        rows = {k: rows[k] for k in order}
        out = {**rows[first], "methods": rows, "sliding": a.sliding,
               "windows": len(units), "window_stride": stride if a.sliding else None}
        what = (f"{len(units)} windows (stride {stride}) of {len(scenes)} scenes" if a.sliding else f"{len(scenes)} scenes")
        label = {"recon": "tokenizer (recon)"}
        shown = {label.get(k, k): v for k, v in rows.items()}
        if a.task == "next":
            md = (f"Task: next (16 teacher-forced forecasts per window), region {a.region}, {what}. Percent; "
                  f"'-' = class absent. 'tokenizer (recon)' = the same target frames through the tokenizer.\n\n"
                  + table1(shown))
        else:
            md = (f"Task: autoregressive (6 GT frames, 6 steps, argmax codes fed back), region {a.region}, {what}. "
                  f"Percent.\n\n" + table2(shown) + "\n\nAverage per-class IoU:\n\n" + table1(shown))
        if len(worlds) > 1:
            md += "\n\n" + table4(rows, variants, a.task)
    out["backend"] = a.backend
    if runtime_models:
        out["models"] = {k: str(v) for k, v in world_paths.items()}
    else:
        out["tokenizer"] = str(a.tokenizer)
        out["worlds"] = {k: str(v) for k, v in world_paths.items()}
    print(md)
    if a.markdown:
        Path(a.markdown).write_text(md + "\n")
    if a.json:
        text = json.dumps(out, indent=2, sort_keys=True)
        if a.json == "-":
            print(text)
        else:
            Path(a.json).write_text(text + "\n")
    return out


if __name__ == "__main__":
    main()
