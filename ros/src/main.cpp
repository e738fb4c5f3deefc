// occwm_ros: the occwm ROS 1 node (docs/on-a-robot.md). Private parameters: ~model (required),
// ~threads, ~precision, ~rollout, ~snapshot, ~snapshot_every, ~world_frame, ~camera_frame,
// ~use_tf, ~tf_timeout, ~stats. Topics and the service are relative to the node's namespace.
#include <csignal>
#include <cstdio>
#include <exception>

#include <ros/ros.h>

#include "node.h"

namespace {
void on_sigterm(int) { ros::requestShutdown(); }
}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "occwm", ros::init_options::NoSigintHandler);
  std::signal(SIGINT, on_sigterm);
  std::signal(SIGTERM, on_sigterm);
  ros::NodeHandle nh, pnh("~");
  occwm::ros_node::NodeParams p;
  if (!pnh.getParam("model", p.model)) {
    ROS_FATAL("occwm: set ~model to a .occwm file");
    return 2;
  }
  pnh.param("threads", p.threads, p.threads);
  pnh.param("precision", p.precision, p.precision);
  pnh.param("rollout", p.rollout, p.rollout);
  pnh.param("snapshot", p.snapshot, p.snapshot);
  pnh.param("snapshot_every", p.snapshot_every, p.snapshot_every);
  pnh.param("world_frame", p.world_frame, p.world_frame);
  pnh.param("camera_frame", p.camera_frame, p.camera_frame);
  pnh.param("use_tf", p.use_tf, p.use_tf);
  pnh.param("tf_timeout", p.tf_timeout, p.tf_timeout);
  pnh.param("stats", p.stats, p.stats);
  try {
    occwm::ros_node::OccwmNode node(nh, p);
    ros::spin();
    node.shutdown();
  } catch (const std::exception& e) {
    ROS_FATAL("occwm: %s", e.what());
    return 1;
  }
  return 0;
}
