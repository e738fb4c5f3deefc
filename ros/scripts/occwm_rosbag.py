#!/usr/bin/python3
"""Writes an occwm scene (.occseq) as a rosbag that replays into the occwm ROS node.

Per frame, at stamp t0 + i / rate: the camera's tf (world -> camera, on /tf), the frame as an
occwm_msgs/OccupancyFrame on PREFIX/frames (header.seq = the frame's index) and, with --plan,
the next frame's pose as an occwm_msgs/PoseSequence on PREFIX/planned_poses just before it (so
that the node publishes the next-state forecast of every frame). What the robot perceived is
written: the observation channel (labels and believed poses) where a frame has one, else the
ground truth, as `occwm predict` feeds its sessions.

    PYTHONPATH=tools/python:build/ros/python /usr/bin/python3 ros/scripts/occwm_rosbag.py \\
        --sequence data/mini/val/scene.occseq --out scene.bag --plan
"""
from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np


def quaternion(m: np.ndarray) -> tuple:
    """Rotation of a 4x4 rigid transform as (x, y, z, w); the largest component first."""
    r = m[:3, :3]
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    if r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        return (0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s)
    if r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        return ((r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s)
    s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
    return ((r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s)


def observed(f):
    """What the robot perceived of an occwm.sequence frame: (labels, cam_to_world, grid_to_world),
    the observation channel where the frame has one, poses as float64 4x4."""
    labels = f.observed if f.observed is not None else f.labels
    cam = f.observed_cam_to_world if f.observed_cam_to_world is not None else f.cam_to_world
    grid = f.observed_grid_to_world if f.observed_grid_to_world is not None else f.grid_to_world
    return labels, np.asarray(cam, dtype=np.float64), np.asarray(grid, dtype=np.float64)


def pose_msg(cam: np.ndarray, grid: np.ndarray):
    """An occwm_msgs/FramePose of two 4x4 matrices."""
    from occwm_msgs.msg import FramePose
    return FramePose(cam_to_world=cam.reshape(-1).tolist(), grid_to_world=grid.reshape(-1).tolist())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sequence", required=True, help="the scene (.occseq)")
    ap.add_argument("--out", required=True, help="the .bag to write (atomically)")
    ap.add_argument("--prefix", default="/occwm", help="topic namespace of frames, planned_poses")
    ap.add_argument("--world-frame", default="world")
    ap.add_argument("--camera-frame", default="camera", help="tf child frame (optical axes)")
    ap.add_argument("--rate", type=float, default=5.0, help="frames per second of the stamps")
    ap.add_argument("--frames", type=int, default=0, help="only the first N frames (0 = all)")
    ap.add_argument("--plan", action="store_true", help="also write the next frame's pose")
    ap.add_argument("--drop", default="", help="frame positions to leave out (a lossy link): 2,3")
    args = ap.parse_args(argv)
    if args.rate <= 0:
        ap.error("--rate must be > 0")

    import rosbag
    import rospy
    from geometry_msgs.msg import TransformStamped
    from occwm_msgs.msg import OccupancyFrame, PoseSequence
    from tf2_msgs.msg import TFMessage

    from occwm import sequence as occseq

    seq = occseq.read_sequence(args.sequence)
    frames = seq.frames[: args.frames] if args.frames > 0 else seq.frames

    drop = {int(x) for x in args.drop.split(",") if x.strip()}
    tmp = args.out + ".tmp"
    t0 = rospy.Time(1000)
    with rosbag.Bag(tmp, "w") as bag:
        for i, f in enumerate(frames):
            stamp = t0 + rospy.Duration.from_sec(i / args.rate)
            labels, cam, grid = observed(f)
            t = TransformStamped()
            t.header.stamp = stamp
            t.header.frame_id = args.world_frame
            t.child_frame_id = args.camera_frame
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = cam[:3, 3]
            (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
             t.transform.rotation.w) = quaternion(cam)
            bag.write("/tf", TFMessage(transforms=[t]), stamp)
            if args.plan and i + 1 < len(seq.frames):
                _, ncam, ngrid = observed(seq.frames[i + 1])
                p = PoseSequence(poses=[pose_msg(ncam, ngrid)])
                p.header.stamp = stamp
                p.header.frame_id = args.world_frame
                bag.write(args.prefix + "/planned_poses", p, stamp)
            m = OccupancyFrame()
            m.header.seq = int(f.index)
            m.header.stamp = stamp
            m.header.frame_id = args.world_frame
            m.dims = list(seq.grid.dims)
            m.voxel_size = float(seq.grid.voxel_size)
            m.pose = pose_msg(cam, grid)
            m.labels = np.ascontiguousarray(labels, dtype=np.uint8).reshape(-1).tobytes()
            if f.in_view is not None:
                m.in_view = np.ascontiguousarray(f.in_view, dtype=np.uint8).reshape(-1).tobytes()
            if i not in drop:
                bag.write(args.prefix + "/frames", m, stamp)
    os.replace(tmp, args.out)
    print(f"occwm_rosbag: {len(frames)} frames of {seq.scene_id} -> {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
