// The occwm ROS 1 node: observes the robot's occupancy frames (camera pose from tf2 or the
// message), forecasts at planned poses (a topic, published continuously) or on request (a
// service), and publishes each forecast as an OccupancyFrame, a PointCloud2 and an RViz
// MarkerArray. Its session survives a restart through a snapshot file. docs/on-a-robot.md.
#pragma once

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <occwm_msgs/Forecast.h>
#include <occwm_msgs/OccupancyFrame.h>
#include <occwm_msgs/PoseSequence.h>
#include <ros/ros.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include "engine.h"
#include "latency.h"

namespace occwm::ros_node {

struct NodeParams {
  std::string model;  // .occwm path
  int threads = 1;
  std::string precision = "auto";  // auto, fp32, bf16
  int rollout = 1;                 // frames forecast per planned-pose message (at most its poses)
  std::string snapshot;            // "" = none; restored on start, saved on shutdown
  int snapshot_every = 0;          // also save every N observed frames (0 = only on shutdown)
  std::string world_frame = "world";
  std::string camera_frame = "camera";  // an optical frame (x right, y down, z forward)
  bool use_tf = true;       // camera pose from tf2; false: the message's pose.cam_to_world
  double tf_timeout = 0.2;  // seconds to wait for the camera's transform
  std::string stats;        // "" = none; JSON counters and latencies written on shutdown
};

// What the node met since it started (reported in ~status and the stats file).
struct NodeCounters {
  long received = 0, observed = 0;
  long dropped = 0;       // frames missing from header.seq (a gap before a received one)
  long duplicated = 0;    // same stamp as the last observed frame: ignored
  long out_of_order = 0;  // older than the last observed frame: ignored
  long missing_tf = 0;    // no camera transform within tf_timeout: ignored
  long bad_frames = 0;    // another grid, sizes, or labels the session refused
  long forecasts = 0;     // forecasts published (topic) or answered (service)
  long snapshots_saved = 0;
};

class OccwmNode {
 public:
  // Loads the model, creates the session, restores the snapshot when one exists, advertises.
  OccwmNode(ros::NodeHandle& nh, const NodeParams& params);
  // Saves the snapshot (when configured) and writes the stats file.
  void shutdown();

  [[nodiscard]] const NodeCounters& counters() const { return counters_; }
  [[nodiscard]] std::string status_json() const;

 private:
  void on_frame(const occwm_msgs::OccupancyFrame::ConstPtr& msg);
  void on_plan(const occwm_msgs::PoseSequence::ConstPtr& msg);
  bool on_forecast(occwm_msgs::Forecast::Request& req, occwm_msgs::Forecast::Response& res);
  // Forecasts `poses` (1: predict, k: rollout) into forecast_labels_; "" or the problem.
  std::string forecast(const std::vector<Pose>& poses);
  std::vector<Pose> plan_poses() const;  // the plan's first ~rollout poses
  void publish(const std_msgs::Header& from, const std::vector<Pose>& poses);
  void save_snapshot();
  void publish_status();

  NodeParams params_;
  std::unique_ptr<Engine> engine_;
  tf2_ros::Buffer tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  ros::Subscriber frames_sub_, plan_sub_;
  ros::Publisher forecast_pub_, cloud_pub_, markers_pub_, observed_markers_pub_, status_pub_;
  ros::ServiceServer forecast_srv_;
  std::optional<occwm_msgs::PoseSequence> plan_;
  std::vector<std::uint8_t> forecast_labels_;
  std::optional<ros::Time> last_stamp_;
  std::optional<std_msgs::Header> last_header_;  // of the last observed frame
  std::optional<std::uint32_t> last_seq_;
  NodeCounters counters_;
  LatencyStats frame_latency_, predict_latency_;
  std::string last_problem_;
};

}  // namespace occwm::ros_node
