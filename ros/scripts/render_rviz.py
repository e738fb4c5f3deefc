#!/usr/bin/python3
"""Renders RViz headless (Xvfb) showing the node's forecast beside the frame it observed, into a
PNG for the docs (docs/images/rviz_forecast.png; docs/on-a-robot.md).

Starts Xvfb, roscore (127.0.0.1, a free port), the node and RViz (ros/rviz/occwm.rviz), feeds the
first N frames of a scene with the next frame's pose as the plan, and grabs the screen
(xwd, then netpbm's xwdtopnm and pnmtopng). The forecast's markers are republished in a frame shifted
along the world's x (a static tf), so that the two grids stand side by side. Needs rviz, xvfb,
x11-apps, netpbm and python3-visualization-msgs; not part of the test suite.

    PYTHONPATH=tools/python:build/ros/generated/python /usr/bin/python3 ros/scripts/render_rviz.py \\
        --sequence data/mini-view/val/scene_0064.occseq --frames 12 --out docs/images/rviz_forecast.png
"""
from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # occwm_rosbag beside this script


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sequence", required=True)
    ap.add_argument("--model", default=str(REPO / "models" / "roboocc-aligned-small.occwm"))
    ap.add_argument("--node", default=str(REPO / "build" / "ros" / "occwm_ros"))
    ap.add_argument("--frames", type=int, default=12, help="frames observed before the picture")
    ap.add_argument("--out", required=True, help="the PNG")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--shift", type=float, default=6.0, help="metres between the two grids")
    args = ap.parse_args(argv)

    tmp = Path(tempfile.mkdtemp(prefix="occwm-rviz-"))
    display = f":{90 + os.getpid() % 9}"
    port = free_port()
    env = dict(os.environ, DISPLAY=display, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1",
               ROS_HOME=str(tmp), LIBGL_ALWAYS_SOFTWARE="1")
    os.environ.update({k: env[k] for k in ("DISPLAY", "ROS_MASTER_URI", "ROS_IP", "ROS_HOME")})
    procs = []

    def start(cmd, name):
        log = open(tmp / f"{name}.log", "w")
        p = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        procs.append(p)
        return p

    try:
        w, h = args.size.split("x")
        start(["Xvfb", display, "-screen", "0", f"{w}x{h}x24", "-nolisten", "tcp"], "xvfb")
        start(["roscore", "-p", str(port)], "roscore")
        import rosgraph
        end = time.monotonic() + 30
        while not rosgraph.Master("/render").is_online():
            if time.monotonic() > end:
                raise RuntimeError("roscore did not start")
            time.sleep(0.1)
        import rospy
        from geometry_msgs.msg import TransformStamped
        from occwm_msgs.msg import OccupancyFrame, PoseSequence
        from occwm_rosbag import observed, pose_msg  # the same reading of a frame as the bag writer
        from tf2_msgs.msg import TFMessage
        from visualization_msgs.msg import Marker, MarkerArray

        from occwm import sequence as occseq

        rospy.init_node("occwm_render", disable_signals=True)
        start([args.node, "__name:=occwm", "__ns:=/occwm", f"_model:={args.model}", "_use_tf:=false"], "node")
        frames = occseq.read_sequence(args.sequence).frames

        # the forecast shifted beside the observed frame; the ceiling (class 1) left out of both,
        # so that the room's inside shows
        beside = rospy.Publisher("/occwm_beside/forecast_markers", MarkerArray, queue_size=2)
        seen = rospy.Publisher("/occwm_beside/observed_markers", MarkerArray, queue_size=2)

        def relay(out, frame):
            def cb(msg):
                msg.markers = [m for m in msg.markers if m.id != 1]
                for m in msg.markers:
                    m.header.frame_id = frame
                out.publish(msg)
            return cb

        rospy.Subscriber("/occwm/forecast_markers", MarkerArray, relay(beside, "beside"))
        rospy.Subscriber("/occwm/observed_markers", MarkerArray, relay(seen, "world"))
        static = rospy.Publisher("/tf_static", TFMessage, queue_size=1, latch=True)
        t = TransformStamped()
        t.header.stamp = rospy.Time.now()
        t.header.frame_id, t.child_frame_id = "world", "beside"
        t.transform.translation.x = args.shift
        t.transform.rotation.w = 1.0
        static.publish(TFMessage(transforms=[t]))

        _, _, g_last = observed(frames[args.frames - 1])
        centre = g_last[:3, :3] @ np.array([2.4, 2.4, 1.0]) + g_last[:3, 3]
        config = (REPO / "ros" / "rviz" / "occwm.rviz").read_text()
        config = config.replace("@FX@", f"{centre[0] + args.shift / 2:.3f}").replace("@FY@", f"{centre[1]:.3f}")
        config = config.replace("@FZ@", f"{centre[2]:.3f}").replace("@W@", w).replace("@H@", h)
        (tmp / "occwm.rviz").write_text(config)
        start(["rviz", "-d", str(tmp / "occwm.rviz")], "rviz")
        labels_pub = rospy.Publisher("/occwm_beside/labels", MarkerArray, queue_size=1, latch=True)
        texts = MarkerArray()
        for i, (text, frame) in enumerate((("observed (the robot's view)", "world"),
                                           ("forecast of the next frame", "beside"))):
            m = Marker()
            m.header.frame_id = frame
            m.ns, m.id, m.type, m.action = "occwm_labels", i, Marker.TEXT_VIEW_FACING, Marker.ADD
            m.pose.position.x, m.pose.position.y, m.pose.position.z = centre[0], centre[1], centre[2] + 2.2
            m.pose.orientation.w = 1.0
            m.scale.z = 0.35
            m.color.r = m.color.g = m.color.b = 0.1
            m.color.a = 1.0
            m.text = text
            texts.markers.append(m)
        labels_pub.publish(texts)
        time.sleep(10)  # RViz up and subscribed

        pub = rospy.Publisher("/occwm/frames", OccupancyFrame, queue_size=10)
        plan = rospy.Publisher("/occwm/planned_poses", PoseSequence, queue_size=10)
        end = time.monotonic() + 20
        while pub.get_num_connections() == 0 and time.monotonic() < end:
            time.sleep(0.1)
        for i in range(args.frames):
            lab, cam, grid = observed(frames[i])
            _, ncam, ngrid = observed(frames[i + 1])
            p = PoseSequence(poses=[pose_msg(ncam, ngrid)])
            p.header.stamp = rospy.Time(1000 + i)
            plan.publish(p)
            time.sleep(0.05)
            m = OccupancyFrame()
            m.header.stamp = rospy.Time(1000 + i)
            m.header.frame_id = "world"
            m.dims = [60, 60, 36]
            m.voxel_size = 0.08
            m.pose = pose_msg(cam, grid)
            m.labels = np.ascontiguousarray(lab, np.uint8).reshape(-1).tobytes()
            pub.publish(m)
            time.sleep(0.4)
        time.sleep(4)
        subprocess.run(["xwd", "-root", "-display", display, "-silent", "-out", str(tmp / "screen.xwd")],
                       check=True, timeout=30)
        out = Path(args.out)
        with open(str(out) + ".tmp.png", "wb") as png:  # netpbm: xwd -> pnm -> png
            pnm = subprocess.run(["xwdtopnm", str(tmp / "screen.xwd")], check=True, timeout=60,
                                 capture_output=True).stdout
            pnm = subprocess.run(["pnmquant", "64"], input=pnm, check=True, timeout=60,
                                 capture_output=True).stdout  # 64 colours: a third of the bytes
            subprocess.run(["pnmtopng", "-compression", "9"], input=pnm, stdout=png, check=True, timeout=60)
        os.replace(str(out) + ".tmp.png", out)
        print(f"render_rviz: {out}", file=sys.stderr)
        return 0
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                    p.wait(timeout=10)
                except (subprocess.TimeoutExpired, ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)


if __name__ == "__main__":
    sys.exit(main())
