"""Pose encoding rel_cam_grid_9d_x2."""
import math
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "python"))

from occwm.model import get_config  # noqa: E402
from occwm.model.pose import (POSE_DIM, POSE_ENCODING, encode_pose, rigid_inverse,  # noqa: E402
                              rotation_from_6d, sequence_poses)

torch.set_num_threads(1)
IDENTITY_9D = [0, 0, 0, 1, 0, 0, 0, 1, 0]


def rigid(rx=0.0, ry=0.0, rz=0.0, t=(0.0, 0.0, 0.0)):
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = torch.tensor([[1, 0, 0], [0, cx, -sx], [0, sx, cx]], dtype=torch.float64)
    Ry = torch.tensor([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]], dtype=torch.float64)
    Rz = torch.tensor([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]], dtype=torch.float64)
    T = torch.eye(4, dtype=torch.float64)
    T[:3, :3] = Rz @ Ry @ Rx
    T[:3, 3] = torch.tensor(t, dtype=torch.float64)
    return T


def test_identity_motion():
    c, g = rigid(0.3, -0.2, 1.0, (1, 2, 3)), rigid(t=(4, 5, 6))
    enc = encode_pose(c, c, g, g)
    assert enc.shape == (POSE_DIM,)
    torch.testing.assert_close(enc, torch.tensor(IDENTITY_9D * 2, dtype=torch.float64))


def test_known_motion_in_camera_frame():
    c0 = rigid(0.1, 0.7, -0.4, (1.0, -2.0, 1.4))
    step = rigid(ry=0.25, t=(0.0, 0.0, 0.3))  # turn and move 0.3 m forward (camera z)
    g0 = rigid(t=(0.5, 0.5, 0.0))
    g1 = rigid(t=(0.7, 0.4, 0.0))  # axis-aligned grid shifted in world = in grid frame
    enc = encode_pose(c0, c0 @ step, g0, g1)
    torch.testing.assert_close(enc[:3], torch.tensor([0.0, 0.0, 0.3], dtype=torch.float64))
    torch.testing.assert_close(rotation_from_6d(enc[3:9]), step[:3, :3])
    torch.testing.assert_close(enc[9:], torch.tensor([0.2, -0.1, 0.0] + IDENTITY_9D[3:], dtype=torch.float64))


def test_invariant_to_world_frame():
    g = torch.Generator().manual_seed(0)
    mats = [rigid(*torch.randn(3, generator=g).tolist(), t=torch.randn(3, generator=g).tolist()) for _ in range(4)]
    W = rigid(0.5, -1.0, 2.0, (10.0, -3.0, 1.0))
    torch.testing.assert_close(encode_pose(*mats), encode_pose(*[W @ m for m in mats]))
    torch.testing.assert_close(rigid_inverse(mats[0]) @ mats[0], torch.eye(4, dtype=torch.float64))


def test_sequence_poses_rows_and_dtypes():
    cams = torch.stack([rigid(0.1 * i, 0, 0.05 * i, (0.1 * i, 0, 0)) for i in range(17)])
    grids = torch.stack([rigid(t=(0.08 * i, 0, 0)) for i in range(17)])
    seq = sequence_poses(cams.float(), grids.float())
    assert seq.shape == (16, POSE_DIM) and seq.dtype == torch.float32
    torch.testing.assert_close(seq[5], encode_pose(cams[5], cams[6], grids[5], grids[6]).float())
    from_numpy = sequence_poses(cams.numpy().astype(np.float32), grids.numpy().astype(np.float32))
    torch.testing.assert_close(from_numpy, seq)


def test_config_records_encoding():
    for preset in ("small", "paper"):
        cfg = get_config(preset).world_model
        assert cfg.pose_encoding == POSE_ENCODING == "rel_cam_grid_9d_x2"
        assert cfg.pose_dim == POSE_DIM == 18
