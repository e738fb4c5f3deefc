"""Golden vectors of the aligned world model's own kernels (runtime/src/kernels/aligned.h):
the history warp into the next grid (features and the vote's log prior) and the voxel head's
finish, from the reference (occwm.model.aligned_inputs, occwm.model.aligned.unpool_cells).

    PYTHONPATH=tools/python /usr/bin/python3 -m occwm.golden_aligned --out tests/golden/aligned

Procedural inputs of our own on a small grid (8 x 6 x 4, K = 13 classes, the person class
included, unknown voxels): three source frames at rotated, translated grid poses, the next
pose, random cell outputs. Identical bytes on every run. Checked by
tests/python/test_aligned.py (regeneration) and tests/cpp/test_aligned_kernels.cpp (the
runtime against it).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from occwm.export import save_safetensors
from occwm.model.aligned import AlignedConfig, known_mass, log_prior, residual_gate, unpool_cells
from occwm.model.aligned_inputs import history_inputs

GRID = (8, 6, 4)
CLASSES = 13
VOXEL = 0.08
EMPTY_SCALE, EPS, PRIOR_SCALE = 0.8, 0.01, 1.75
GATE_POWER = 2.0


def grid_pose(yaw_deg: float, t) -> np.ndarray:
    a = np.deg2rad(yaw_deg)
    m = np.eye(4, dtype=np.float32)
    m[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    m[:3, 3] = t
    return m


def tensors() -> dict:
    rng = np.random.default_rng(20261222)
    n = int(np.prod(GRID))
    labels = rng.integers(0, CLASSES, (3, n)).astype(np.uint8)
    labels[rng.random((3, n)) < 0.3] = 255
    labels[:, rng.random(n) < 0.5] = 0  # mostly empty space, as a room
    labels = labels.reshape((3,) + GRID)
    poses = np.stack([grid_pose(4.0, [0.05, -0.02, 0.0]), grid_pose(-7.0, [0.11, 0.07, 0.01]),
                      grid_pose(12.0, [-0.09, 0.13, -0.02])])
    nxt = grid_pose(2.0, [0.03, 0.04, 0.0])
    out = {"labels": torch.from_numpy(labels), "grid_to_world": torch.from_numpy(poses),
           "next_grid_to_world": torch.from_numpy(nxt)}
    acfg = AlignedConfig(num_classes=CLASSES, grid=GRID)
    for count in (1, 3):  # sources newest first: frame 0 is the newest
        pooled, vote = history_inputs([(labels[i], poses[i]) for i in range(count)], nxt, VOXEL, CLASSES)
        scale = torch.ones(CLASSES)
        scale[0] = EMPTY_SCALE
        prior = torch.log(vote * scale.view(-1, 1, 1, 1) + EPS)
        out[f"features_{count}"] = pooled.contiguous()  # (2 (K + 2), X', Y', Z)
        out[f"prior_{count}"] = prior.contiguous()  # (K, X, Y, Z)
    g = torch.Generator().manual_seed(7)
    cells = (GRID[0] // 2, GRID[1] // 2)
    u = torch.randn(cells + (acfg.out_features,), generator=g) * 2.0
    logits = unpool_cells(u, acfg) + PRIOR_SCALE * out["prior_3"]
    out["decoded"] = u.contiguous()  # (X', Y', 4 Z K)
    out["logits"] = logits.contiguous()  # (K, X, Y, Z)
    out["labels_13"] = logits.argmax(0).to(torch.uint8).contiguous()
    out["labels_12"] = logits[:12].argmax(0).to(torch.uint8).contiguous()
    # The per-voxel fusion MLP (AlignedConfig.fusion_hidden = 4) on the same decoded logits.
    hidden = 4
    w_in = torch.randn(hidden, 2 * CLASSES, generator=g) * 0.4
    b_in = torch.randn(hidden, generator=g) * 0.1
    w_out = torch.randn(CLASSES, hidden, generator=g) * 0.4
    b_out = torch.randn(CLASSES, generator=g) * 0.1
    dec = unpool_cells(u, acfg)
    x = torch.cat([dec, out["prior_3"]], 0).reshape(2 * CLASSES, -1)
    f = w_out @ torch.relu(w_in @ x + b_in[:, None]) + b_out[:, None]
    fused = logits + f.reshape(logits.shape)
    out.update({"fusion.in.weight": w_in, "fusion.in.bias": b_in, "fusion.out.weight": w_out,
                "fusion.out.bias": b_out, "logits_fused": fused.contiguous(),
                "labels_fused_13": fused.argmax(0).to(torch.uint8).contiguous()})
    # prior_known: the prior over the vote's class mass m, and m as the fusion's last input.
    kcfg = AlignedConfig(num_classes=CLASSES, grid=GRID, empty_scale=EMPTY_SCALE, prior_eps=EPS,
                         prior_known=True)
    _, vote3 = history_inputs([(labels[i], poses[i]) for i in range(3)], nxt, VOXEL, CLASSES)
    kprior, m = log_prior(vote3, kcfg), known_mass(vote3)
    w_k = torch.cat([w_in, torch.randn(hidden, 1, generator=g)], 1)
    xk = torch.cat([dec, kprior, m], 0).reshape(2 * CLASSES + 1, -1)
    fk = unpool_cells(u, acfg) + PRIOR_SCALE * kprior + \
        (w_out @ torch.relu(w_k @ xk + b_in[:, None]) + b_out[:, None]).reshape(logits.shape)
    out.update({"prior_known_3": kprior.contiguous(), "known_3": m[0].contiguous(),
                "fusion_known.in.weight": w_k, "logits_fused_known": fk.contiguous(),
                "labels_fused_known_13": fk.argmax(0).to(torch.uint8).contiguous()})
    # The residual gate (gate_power = GATE_POWER): s prior + (1 - m)^power (decoded (+ fusion)).
    gate = residual_gate(m, GATE_POWER)
    resid = unpool_cells(u, acfg) + \
        (w_out @ torch.relu(w_k @ xk + b_in[:, None]) + b_out[:, None]).reshape(logits.shape)
    gk = PRIOR_SCALE * kprior + gate * resid
    gd = PRIOR_SCALE * kprior + gate * unpool_cells(u, acfg)
    out.update({"logits_gated_known": gk.contiguous(),
                "labels_gated_known_13": gk.argmax(0).to(torch.uint8).contiguous(),
                "logits_gated": gd.contiguous(),
                "labels_gated_13": gd.argmax(0).to(torch.uint8).contiguous()})
    return out


def write(out_dir) -> Path:
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    meta = {"grid": "x".join(map(str, GRID)), "classes": str(CLASSES), "voxel_size": str(VOXEL),
            "empty_scale": str(EMPTY_SCALE), "eps": str(EPS), "prior_scale": str(PRIOR_SCALE),
            "gate_power": str(GATE_POWER)}
    path = d / "kernels.safetensors"
    save_safetensors(path, tensors(), meta)
    return path


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="tests/golden/aligned")
    a = ap.parse_args(argv)
    p = write(a.out)
    print(f"{p}  {p.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
