"""The evaluation protocols run by the C++ runtime through its Python binding
(`occwm.evaluate --backend runtime --model M.occwm`): the same units, frames, poses and metrics
as the PyTorch protocols in occwm.evaluate and as `occwm eval --model` in C++.

- next: observe frame 0, forecast frame 1 at its pose, observe the real frame 1, ... (16
  teacher-forced forecasts), one Session per unit; 'recon' = the same target frames through the
  first model's tokenizer (encode -> decode).
- autoregressive: observe the first 6 frames, then one 6-step rollout at the recorded poses
  (each forecast fed back by the runtime, as `occwm eval` does with predict + observe_forecast).
- recon: encode -> decode every frame of every scene.
The sessions are fed each frame's observation channel (observed labels and believed poses, the
target's pose included; the ground truth where a frame has none: Scene.observed*), forecasts are
scored against the ground-truth labels, as `occwm eval --model` does; region unseen counts the
target voxels no observed history frame knows (occwm.protocol; rollouts: the 6 context frames).
"""
from __future__ import annotations

import time
from typing import Dict, List

from occwm import metrics

NEXT_STEPS = 16
AR_CONTEXT, AR_STEPS = 6, 6


def _pose(scene, f: int):
    """The pose a session is given for frame f: the believed one (the observation channel's)."""
    return (scene.observed_cam_to_world[f], scene.observed_grid_to_world[f])


def _classes(units) -> int:
    """The class count the units are scored with: the largest of their scenes' class tables."""
    return max([getattr(u.scene, "classes", 12) for u in units], default=12)


def _check_grid(name: str, model, scene) -> None:
    if tuple(scene.labels.shape[1:]) != tuple(model.grid):
        raise SystemExit(f"{scene.path}: grid {scene.labels.shape[1:]} is not {name}'s {model.grid}")


def eval_next(runtime, models: Dict[str, object], units, region_mask, region: str, threads: int,
              log) -> Dict[str, metrics.Confusion]:
    conf = {name: metrics.Confusion(_classes(units)) for name in ["recon", *models]}
    first = next(iter(models.values()))
    recon = runtime.Session(first, threads=threads)
    t0 = time.perf_counter()
    for n, u in enumerate(units):
        s = u.scene
        masks = [region_mask(u, u.start + 1 + t, region) for t in range(NEXT_STEPS)]
        for t in range(NEXT_STEPS):
            f = u.start + 1 + t
            conf["recon"].add(s.labels[f], recon.decode(recon.encode(s.labels[f])), masks[t])
        for name, m in models.items():
            _check_grid(name, m, s)
            session = runtime.Session(m, threads=threads, max_rollout=1)
            for t in range(NEXT_STEPS):
                session.observe(s.observed[u.start + t], _pose(s, u.start + t))
                pred = session.predict(_pose(s, u.start + t + 1))
                conf[name].add(s.labels[u.start + t + 1], pred, masks[t])
        log(f"eval next (runtime): {n + 1}/{len(units)} ({time.perf_counter() - t0:.0f} s)")
    return conf


def eval_autoregressive(runtime, models: Dict[str, object], units, region_mask, region: str,
                        threads: int, log) -> Dict[str, List[metrics.Confusion]]:
    conf = {name: [metrics.Confusion(_classes(units)) for _ in range(AR_STEPS)] for name in models}
    t0 = time.perf_counter()
    for n, u in enumerate(units):
        s = u.scene
        # The rollout's history is its context: the forecasts fed back are not observations.
        masks = [region_mask(u, u.start + AR_CONTEXT + k, region, u.start + AR_CONTEXT)
                 for k in range(AR_STEPS)]
        for name, m in models.items():
            _check_grid(name, m, s)
            session = runtime.Session(m, threads=threads, max_rollout=AR_STEPS)
            for t in range(AR_CONTEXT):
                session.observe(s.observed[u.start + t], _pose(s, u.start + t))
            future = [_pose(s, u.start + AR_CONTEXT + k) for k in range(AR_STEPS)]
            preds = session.rollout(future)
            for k in range(AR_STEPS):
                f = u.start + AR_CONTEXT + k
                conf[name][k].add(s.labels[f], preds[k], masks[k])
        log(f"eval autoregressive (runtime): {n + 1}/{len(units)} ({time.perf_counter() - t0:.0f} s)")
    return conf


def eval_recon(runtime, model, units, region_mask, region: str, threads: int, log) -> metrics.Confusion:
    conf = metrics.Confusion(_classes(units))
    session = runtime.Session(model, threads=threads)
    t0 = time.perf_counter()
    for n, u in enumerate(units):
        for t in range(len(u.scene)):
            lab = u.scene.labels[t]
            conf.add(lab, session.decode(session.encode(lab)), region_mask(u, t, region))
        log(f"eval recon (runtime): {n + 1}/{len(units)} scenes ({time.perf_counter() - t0:.0f} s)")
    return conf
