"""The occwm ROS node (occwm_ros) against a real roscore.

The test starts roscore itself on a free port of 127.0.0.1 (ROS_IP=127.0.0.1), every process in
its own process group, each wait bounded, and stops everything it started. Checked:
- a scene written by ros/scripts/occwm_rosbag.py and replayed with `rosbag play` gives, for every
  frame, a published next-state forecast equal bit for bit to `occwm predict --task next`;
- dropped (header.seq gaps, from a bag with frames left out), duplicated and out-of-order
  frames, frames of another grid and frames without a camera transform (tf) are counted and
  logged, and the node keeps running;
- a node killed with SIGKILL and restarted resumes from its snapshot: its forecast (the service)
  equals the uninterrupted stream's bit for bit.
ctest runs it (ros/test/CMakeLists.txt) with OCCWM_ROS_NODE, OCCWM_BIN and PYTHONPATH set (the
generated occwm_msgs Python modules included). By hand, from the repository root:

    OCCWM_BIN=build/tools/cli/occwm OCCWM_ROS_NODE=build/ros/occwm_ros \\
    PYTHONPATH=tools/python:build/ros/generated/python /usr/bin/python3 -m pytest -q ros/test
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(os.environ.get("OCCWM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
NODE = Path(os.environ.get("OCCWM_ROS_NODE", REPO / "build" / "ros" / "occwm_ros"))
OCCWM = Path(os.environ.get("OCCWM_BIN", REPO / "build" / "tools" / "cli" / "occwm"))
MODEL = REPO / "models" / "roboocc-aligned-small.occwm"
sys.path.insert(0, str(REPO / "tools" / "python"))

rospy = pytest.importorskip("rospy", reason="ROS 1 (python3-rospy) is not installed")
from occwm import sequence as occseq  # noqa: E402
from occwm_msgs.msg import OccupancyFrame  # noqa: E402
from occwm_msgs.srv import Forecast  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

sys.path.insert(0, str(REPO / "ros" / "scripts"))
import occwm_rosbag  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(cond, timeout: float, what: str, interval: float = 0.02):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def stop(p: subprocess.Popen, sig=signal.SIGINT, timeout: float = 20.0) -> None:
    if p.poll() is not None:
        return
    try:
        os.killpg(p.pid, sig)
        p.wait(timeout=timeout)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=10)


@pytest.fixture(scope="module")
def ros_env(tmp_path_factory):
    home = tmp_path_factory.mktemp("ros-home")
    port = free_port()
    env = {"ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_IP": "127.0.0.1",
           "ROS_HOME": str(home), "ROS_LOG_DIR": str(home / "log")}
    os.environ.update(env)  # this process's rospy node too
    env = dict(os.environ)
    log = open(home / "roscore.log", "w")
    core = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        import rosgraph
        wait_for(lambda: rosgraph.Master("/occwm_test").is_online(), 30, "roscore")
        rospy.init_node("occwm_test", anonymous=True, disable_signals=True)
        yield env
    finally:
        rospy.signal_shutdown("test done")
        stop(core, signal.SIGINT, 20)
        log.close()


class Node:
    """One occwm_ros process in namespace /occwm, its status, forecasts and log."""

    def __init__(self, env, tmp: Path, name: str, *params: str):
        self.log_path = tmp / f"{name}.log"
        self.log = open(self.log_path, "w")
        self.stats = tmp / f"{name}.stats.json"
        self.status = None
        self.forecasts = []
        self.sub_status = rospy.Subscriber("/occwm/status", String, self._on_status)
        self.sub_forecast = rospy.Subscriber("/occwm/forecast", OccupancyFrame, self.forecasts.append)
        args = [str(NODE), "__name:=occwm", "__ns:=/occwm", f"_model:={MODEL}", f"_stats:={self.stats}",
                *params]
        self.p = subprocess.Popen(args, env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                  start_new_session=True)
        wait_for(lambda: self.status is not None or self.p.poll() is not None, 60, "the node's status")
        assert self.p.poll() is None, f"the node exited: {self.log_path.read_text()}"

    def _on_status(self, msg):
        self.status = json.loads(msg.data)

    def wait_received(self, n: int, timeout: float = 30):
        wait_for(lambda: self.status and self.status["received"] >= n, timeout, f"{n} frames received")

    def close(self, sig=signal.SIGINT) -> str:
        stop(self.p, sig)
        self.sub_status.unregister()
        self.sub_forecast.unregister()
        self.log.close()
        return self.log_path.read_text()


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("ros-scene")
    # With people: the data's class table is the model's 13 classes (on 12-class data `occwm
    # predict` restricts the forecast to the data's classes; the node forecasts the model's).
    subprocess.run([str(OCCWM), "synth", "--split", "tiny", "--seed", "5", "--frames", "20", "--people",
                    "--out", str(out), "--quiet"], check=True, timeout=120)
    seq = sorted((out / "val").glob("*.occseq"))[0]
    pred = out / "pred"
    subprocess.run([str(OCCWM), "predict", "--model", str(MODEL), "--sequence", str(seq), "--task", "next",
                    "--out", str(pred), "--render-frames", "0"], check=True, timeout=300,
                   stdout=subprocess.DEVNULL)
    (cli,) = pred.glob("*.next.occseq")
    return seq, occseq.read_sequence(seq).frames, {f.index: f.labels for f in occseq.read_sequence(cli).frames}


def frame_msg(f, stamp, dims=(60, 60, 36)) -> OccupancyFrame:
    m = OccupancyFrame()  # rospy numbers header.seq itself
    m.header.stamp = stamp
    m.header.frame_id = "world"
    m.dims = list(dims)
    m.voxel_size = 0.08
    _, cam, grid = occwm_rosbag.observed(f)
    m.pose = occwm_rosbag.pose_msg(cam, grid)
    m.labels = np.ascontiguousarray(f.labels, np.uint8).reshape(-1).tobytes()
    return m


def labels_of(msg) -> np.ndarray:
    return np.frombuffer(bytes(msg.labels), np.uint8).reshape(60, 60, 36)


def play(bag: Path, env, *topics: str, timeout: float = 120) -> None:
    """`rosbag play` of the topics the node subscribes to, once each has its subscriber connected.

    Without the wait, messages published before the node's subscription connects are lost (CI saw
    a lossy replay miss its first frames). Only subscribed topics are played: the wait is per topic.
    """
    subprocess.run(["rosbag", "play", "-q", "--wait-for-subscribers", str(bag), "--topics", *topics],
                   env=env, check=True, timeout=timeout, stdout=subprocess.DEVNULL)


def publisher(topic, cls):
    pub = rospy.Publisher(topic, cls, queue_size=100)
    wait_for(lambda: pub.get_num_connections() > 0, 20, f"a subscriber of {topic}")
    return pub


def test_replayed_bag_forecasts_equal_occwm_predict(ros_env, scene, tmp_path):
    seq, frames, cli = scene
    bag = tmp_path / "scene.bag"
    assert occwm_rosbag.main(["--sequence", str(seq), "--out", str(bag), "--plan"]) == 0
    node = Node(ros_env, tmp_path, "replay", "_use_tf:=false")
    try:
        play(bag, ros_env, "/occwm/frames", "/occwm/planned_poses")
        node.wait_received(len(frames))
        wait_for(lambda: node.status["observed"] == len(frames), 10, "every frame observed")
        time.sleep(0.5)  # the last forecasts in flight
        stamps = {}
        for m in node.forecasts:
            stamps.setdefault(m.header.stamp.to_nsec(), []).append(m)
        compared = 0
        for t in range(len(frames) - 1):
            if frames[t + 1].index not in cli:  # `occwm predict` forecasts 16 steps
                continue
            compared += 1
            want_pose = np.asarray(frames[t + 1].cam_to_world, np.float64).reshape(-1)
            stamp = (rospy.Time(1000) + rospy.Duration.from_sec(t / 5.0)).to_nsec()  # as the writer
            at_t = [m for m in stamps.get(stamp, [])
                    if np.array_equal(np.asarray(m.pose.cam_to_world), want_pose)]
            assert at_t, f"no forecast of frame {t + 1} published after frame {t}"
            for m in at_t:
                assert np.array_equal(labels_of(m), cli[frames[t + 1].index]), f"forecast of frame {t + 1}"
        assert compared == len(cli) == 16
        s = node.status
        assert (s["dropped"], s["duplicated"], s["out_of_order"], s["bad_frames"]) == (0, 0, 0, 0)
    finally:
        log = node.close()
    stats = json.loads(node.stats.read_text())
    assert stats["latency_ms"]["count"] == len(frames) - 1 or stats["latency_ms"]["count"] >= 1
    print(f"node latency receipt -> publish p50 {stats['latency_ms']['p50']:.2f} ms "
          f"p99 {stats['latency_ms']['p99']:.2f} ms; predict p50 {stats['predict_ms']['p50']:.2f} ms",
          file=sys.stderr)
    assert "stopped" in log


def test_faults_are_counted_and_the_node_keeps_running(ros_env, scene, tmp_path):
    _, frames, _ = scene
    node = Node(ros_env, tmp_path, "faults", "_use_tf:=true", "_tf_timeout:=0.3")
    try:
        pub = publisher("/occwm/frames", OccupancyFrame)
        tf = publisher("/tf", TFMessage)
        st = [rospy.Time(2000 + i) for i in range(10)]

        def send(i, frame, **kw):
            pub.publish(frame_msg(frame, st[i], **kw))

        def send_tf(i, f):
            from geometry_msgs.msg import TransformStamped
            t = TransformStamped()
            t.header.stamp = st[i]
            t.header.frame_id = "world"
            t.child_frame_id = "camera"
            cam = np.asarray(f.cam_to_world, np.float64)
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = cam[:3, 3]
            q = occwm_rosbag.quaternion(cam)
            t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w = q
            tf.publish(TFMessage(transforms=[t]))

        send(0, frames[0])  # no transform at all: missing tf
        node.wait_received(1)
        for i in (1, 2, 3):
            send_tf(i, frames[i])
        time.sleep(0.3)
        send(1, frames[1])
        send(2, frames[2])
        node.wait_received(3)
        send(2, frames[2])  # duplicate
        send(1, frames[1])  # out of order
        send(3, frames[3], dims=(60, 36, 60))  # another grid
        send(3, frames[3])
        node.wait_received(7)
        s = node.status
        assert s["missing_tf"] == 1 and s["duplicated"] == 1 and s["out_of_order"] == 1
        assert s["bad_frames"] == 1 and s["observed"] == 3 and s["dropped"] == 0
        assert node.p.poll() is None, "the node stopped"
    finally:
        log = node.close()
    # Frames lost on the way: a bag whose frames 2 and 3 are missing (header.seq keeps the
    # frames' indices); the session takes the gap as a longer step.
    bag = tmp_path / "lossy.bag"
    seq = scene[0]
    assert occwm_rosbag.main(["--sequence", str(seq), "--out", str(bag), "--frames", "6", "--drop", "2,3"]) == 0
    lossy = Node(ros_env, tmp_path, "lossy", "_use_tf:=true")
    try:
        play(bag, ros_env, "/occwm/frames", "/tf")
        lossy.wait_received(4)
        assert (lossy.status["dropped"], lossy.status["observed"]) == (2, 4), lossy.status
    finally:
        lossy.close()
    for what in ("no camera pose", "repeats the last one's stamp", "is older than", "grid 60x36x60"):
        assert what in log, f"not logged: {what}"


def test_killed_node_resumes_from_its_snapshot(ros_env, scene, tmp_path):
    _, frames, cli = scene
    snap = tmp_path / "node.occsnap"
    params = ("_use_tf:=false", f"_snapshot:={snap}", "_snapshot_every:=1")
    node = Node(ros_env, tmp_path, "first", *params)
    try:
        pub = publisher("/occwm/frames", OccupancyFrame)
        for t in range(6):
            pub.publish(frame_msg(frames[t], rospy.Time(3000 + t)))
        node.wait_received(6)
        wait_for(lambda: node.status["snapshots_saved"] == 6, 20, "six snapshots")
    finally:
        node.close(signal.SIGKILL)
    pub.unregister()
    node = Node(ros_env, tmp_path, "restarted", *params)
    try:
        assert node.status["frames_observed"] == 6, node.status
        pub = publisher("/occwm/frames", OccupancyFrame)
        for t in range(6, 9):
            pub.publish(frame_msg(frames[t], rospy.Time(3000 + t)))
        node.wait_received(3)
        rospy.wait_for_service("/occwm/forecast", timeout=20)
        call = rospy.ServiceProxy("/occwm/forecast", Forecast)
        f = frames[9]
        res = call([occwm_rosbag.pose_msg(*occwm_rosbag.observed(f)[1:])])
        assert res.ok, res.message
        assert np.array_equal(labels_of(res.forecasts[0]), cli[f.index]), "resumed forecast differs"
    finally:
        log = node.close()
    assert "restored" in log
