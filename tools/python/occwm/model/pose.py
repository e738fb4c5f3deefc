"""Pose condition of the world model: encoding name "rel_cam_grid_9d_x2", 18 numbers per frame.

For input frame t (whose output forecasts frame t+1):

    cam_rel  = inv(C_t) @ C_{t+1}     C = cam_to_world (OpenCV camera axes: x right, y down, z fwd)
    grid_rel = inv(G_t) @ G_{t+1}     G = grid_to_world (grid-frame metres -> world metres)

    encoding = [ cam_rel.t (3),  cam_rel.R[:, 0] (3),  cam_rel.R[:, 1] (3),
                 grid_rel.t (3), grid_rel.R[:, 0] (3), grid_rel.R[:, 1] (3) ]

i.e. for each transform the translation in metres followed by the 6D rotation representation
(first two columns of R, Zhou et al. 2019: continuous, unlike Euler angles or quaternions).
Both are relative to frame t, so the encoding is invariant to the choice of world frame. The
camera part says how the viewpoint moves; the grid part where the next box lies in the
current box's coordinates (the frame the tokens live in). With the benchmark's axis-aligned
grids the grid rotation is the identity and its 6D part constant (1,0,0, 0,1,0); it is kept so
that rotating grids (e.g. synthetic ones) need no new encoding. Identity motion encodes as
[0,0,0, 1,0,0, 0,1,0] twice.

Computed in float64, returned in the input's floating type (float32 for float32 inputs).
"""
from __future__ import annotations

import torch

POSE_ENCODING = "rel_cam_grid_9d_x2"
POSE_DIM = 18


def rigid_inverse(T: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid 4x4 transforms (..., 4, 4): [R^T, -R^T t; 0, 1]."""
    R, t = T[..., :3, :3], T[..., :3, 3:]
    Rt = R.transpose(-1, -2)
    out = torch.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3:] = -Rt @ t
    out[..., 3, 3] = 1.0
    return out


def relative_transform(T_cur: torch.Tensor, T_next: torch.Tensor) -> torch.Tensor:
    """inv(T_cur) @ T_next: the next frame expressed in the current one."""
    return rigid_inverse(T_cur) @ T_next


def rigid_to_9d(T: torch.Tensor) -> torch.Tensor:
    """(..., 4, 4) -> (..., 9): translation, then the first two columns of R."""
    return torch.cat([T[..., :3, 3], T[..., :3, 0], T[..., :3, 1]], dim=-1)


def rotation_from_6d(r6: torch.Tensor) -> torch.Tensor:
    """Inverse of the 6D part (Gram-Schmidt): (..., 6) columns a1, a2 -> (..., 3, 3)."""
    a1, a2 = r6[..., :3], r6[..., 3:]
    b1 = a1 / a1.norm(dim=-1, keepdim=True)
    b2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = b2 / b2.norm(dim=-1, keepdim=True)
    return torch.stack([b1, b2, torch.cross(b1, b2, dim=-1)], dim=-1)


def encode_pose(cam_cur, cam_next, grid_cur, grid_next) -> torch.Tensor:
    """4x4 cam_to_world and grid_to_world of frames t and t+1 (..., 4, 4) -> (..., 18)."""
    tensors = [torch.as_tensor(x) for x in (cam_cur, cam_next, grid_cur, grid_next)]
    out_dtype = tensors[0].dtype if tensors[0].is_floating_point() else torch.float32
    c0, c1, g0, g1 = (x.to(torch.float64) for x in tensors)
    enc = torch.cat([rigid_to_9d(relative_transform(c0, c1)),
                     rigid_to_9d(relative_transform(g0, g1))], dim=-1)
    return enc.to(out_dtype)


def sequence_poses(cam_to_world, grid_to_world) -> torch.Tensor:
    """Per-frame conditions of a sequence: (T+1, 4, 4) each -> (T, 18), row t = frame t -> t+1.

    A 17-frame training window gives the 16 conditions of its 16 input frames.
    """
    c = torch.as_tensor(cam_to_world)
    g = torch.as_tensor(grid_to_world)
    return encode_pose(c[..., :-1, :, :], c[..., 1:, :, :], g[..., :-1, :, :], g[..., 1:, :, :])
