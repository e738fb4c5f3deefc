#include "node.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <std_msgs/String.h>
#include <visualization_msgs/MarkerArray.h>

#include "convert.h"

namespace occwm::ros_node {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

}  // namespace

OccwmNode::OccwmNode(ros::NodeHandle& nh, const NodeParams& params) : params_(params) {
  if (params_.rollout < 1) throw std::invalid_argument("~rollout must be >= 1");
  engine_ = std::make_unique<Engine>(params_.model, params_.threads, params_.precision);
  forecast_labels_.resize(static_cast<std::size_t>(engine_->facts().voxel_count));
  if (!params_.snapshot.empty() && std::filesystem::exists(params_.snapshot)) {
    try {
      engine_->restore_snapshot(params_.snapshot);
      ROS_INFO("occwm: restored %s: %d frames observed", params_.snapshot.c_str(),
               engine_->counts().frames_observed);
    } catch (const std::exception& e) {
      // A refused snapshot leaves the session empty: it refills its history from the stream.
      ROS_ERROR("occwm: snapshot not restored (starting empty): %s", e.what());
    }
  }
  if (params_.use_tf) tf_listener_ = std::make_unique<tf2_ros::TransformListener>(tf_buffer_);
  forecast_pub_ = nh.advertise<occwm_msgs::OccupancyFrame>("forecast", 4);
  cloud_pub_ = nh.advertise<sensor_msgs::PointCloud2>("forecast_cloud", 4);
  markers_pub_ = nh.advertise<visualization_msgs::MarkerArray>("forecast_markers", 4);
  observed_markers_pub_ = nh.advertise<visualization_msgs::MarkerArray>("observed_markers", 4);
  status_pub_ = nh.advertise<std_msgs::String>("status", 16, /*latch=*/true);
  frames_sub_ = nh.subscribe("frames", 16, &OccwmNode::on_frame, this);
  plan_sub_ = nh.subscribe("planned_poses", 4, &OccwmNode::on_plan, this);
  forecast_srv_ = nh.advertiseService("forecast", &OccwmNode::on_forecast, this);
  ROS_INFO("occwm: model %s (%s), %d thread(s), %s, world model %s", engine_->facts().name.c_str(),
           params_.model.c_str(), params_.threads, engine_->precision().c_str(),
           engine_->runs_world_model() ? "on" : "off");
  publish_status();
}

// Every observed frame is forecast at the latest plan. A plan stamped at or before the last
// observed frame (it arrived after the frame it was made for) is forecast at once as well; a
// newer one waits for its frame, so that each frame is forecast once and, when the plan's first
// pose is where the robot goes, the next observe reuses that forecast's world step.
void OccwmNode::on_plan(const occwm_msgs::PoseSequence::ConstPtr& msg) {
  plan_ = *msg;
  if (!last_header_ || plan_->poses.empty() || msg->header.stamp > last_header_->stamp) return;
  publish(*last_header_, plan_poses());
}

std::vector<Pose> OccwmNode::plan_poses() const {
  std::vector<Pose> poses;
  const std::size_t k = std::min(plan_->poses.size(), static_cast<std::size_t>(params_.rollout));
  for (std::size_t i = 0; i < k; ++i) poses.push_back(from_msg(plan_->poses[i]));
  return poses;
}

void OccwmNode::on_frame(const occwm_msgs::OccupancyFrame::ConstPtr& msg) {
  const Clock::time_point t0 = Clock::now();
  ++counters_.received;
  const std_msgs::Header& h = msg->header;
  // Messages that never arrived: gaps in header.seq (a publisher that numbers its frames, such
  // as a replayed bag; rospy numbers every message it sends).
  if (last_seq_ && h.seq > *last_seq_ + 1) counters_.dropped += h.seq - *last_seq_ - 1;
  if (!last_seq_ || h.seq > *last_seq_) last_seq_ = h.seq;
  if (last_stamp_ && h.stamp == *last_stamp_) {
    ++counters_.duplicated;
    ROS_WARN("occwm: frame %u at %.6f repeats the last one's stamp: ignored", h.seq,
             h.stamp.toSec());
    publish_status();
    return;
  }
  if (last_stamp_ && h.stamp < *last_stamp_) {
    ++counters_.out_of_order;
    ROS_WARN("occwm: frame %u at %.6f is older than the last observed (%.6f): ignored", h.seq,
             h.stamp.toSec(), last_stamp_->toSec());
    publish_status();
    return;
  }
  if (const std::string bad = check_frame(*msg, engine_->facts()); !bad.empty()) {
    ++counters_.bad_frames;
    last_problem_ = bad;
    ROS_ERROR("occwm: frame %u refused: %s", h.seq, bad.c_str());
    publish_status();
    return;
  }
  Pose pose = from_msg(msg->pose);
  if (params_.use_tf) {
    try {
      const geometry_msgs::TransformStamped t = tf_buffer_.lookupTransform(
          params_.world_frame, params_.camera_frame, h.stamp, ros::Duration(params_.tf_timeout));
      pose.cam_to_world = to_matrix(t.transform);
    } catch (const tf2::TransformException& e) {
      ++counters_.missing_tf;
      ROS_WARN("occwm: frame %u ignored: no camera pose (%s)", h.seq, e.what());
      publish_status();
      return;
    }
  }
  if (const std::string bad = engine_->observe(msg->labels, pose); !bad.empty()) {
    ++counters_.bad_frames;
    last_problem_ = bad;
    ROS_ERROR("occwm: frame %u refused: %s", h.seq, bad.c_str());
    publish_status();
    return;
  }
  last_stamp_ = h.stamp;
  last_header_ = h;
  if (observed_markers_pub_.getNumSubscribers() > 0) {  // the frame as observed, for RViz
    std_msgs::Header wh = h;
    wh.frame_id = params_.world_frame;
    visualization_msgs::MarkerArray markers;
    fill_markers(markers, wh, engine_->facts(), pose, msg->labels.data(), "occwm_observed");
    observed_markers_pub_.publish(markers);
  }
  ++counters_.observed;
  if (engine_->counts().reset_by_pose_jump)
    ROS_WARN("occwm: frame %u: the pose jumped; the history was reset", h.seq);
  if (plan_ && !plan_->poses.empty()) {
    publish(h, plan_poses());
    frame_latency_.add(ms_since(t0));
  }
  if (params_.snapshot_every > 0 && counters_.observed % params_.snapshot_every == 0)
    save_snapshot();
  if (counters_.observed % 100 == 0 && frame_latency_.count() > 0) {
    ROS_INFO(
        "occwm: %ld frames; latency receipt -> publish p50 %.2f ms, p99 %.2f ms (predict p50 "
        "%.2f ms)",
        counters_.observed, frame_latency_.percentile(0.5), frame_latency_.percentile(0.99),
        predict_latency_.percentile(0.5));
  }
  publish_status();
}

std::string OccwmNode::forecast(const std::vector<Pose>& poses) {
  const Clock::time_point t0 = Clock::now();
  std::string bad = engine_->forecast(poses, forecast_labels_);
  if (bad.empty()) predict_latency_.add(ms_since(t0));
  return bad;
}

void OccwmNode::publish(const std_msgs::Header& from, const std::vector<Pose>& poses) {
  if (const std::string bad = forecast(poses); !bad.empty()) {
    last_problem_ = bad;
    ROS_ERROR("occwm: forecast failed: %s", bad.c_str());
    return;
  }
  const ModelFacts& m = engine_->facts();
  const std::size_t v = static_cast<std::size_t>(m.voxel_count);
  std_msgs::Header h = from;
  h.frame_id = params_.world_frame;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const std::uint8_t* labels = forecast_labels_.data() + i * v;
    occwm_msgs::OccupancyFrame f;
    fill_frame(f, h, m, poses[i], labels);
    forecast_pub_.publish(f);
    if (i == 0) {  // the next frame: as a cloud and as markers
      if (cloud_pub_.getNumSubscribers() > 0) {
        sensor_msgs::PointCloud2 cloud;
        fill_cloud(cloud, h, m, poses[i], labels);
        cloud_pub_.publish(cloud);
      }
      if (markers_pub_.getNumSubscribers() > 0) {
        visualization_msgs::MarkerArray markers;
        fill_markers(markers, h, m, poses[i], labels, "occwm_forecast");
        markers_pub_.publish(markers);
      }
    }
  }
  ++counters_.forecasts;
}

bool OccwmNode::on_forecast(occwm_msgs::Forecast::Request& req,
                            occwm_msgs::Forecast::Response& res) {
  std::vector<Pose> poses;
  for (const auto& p : req.poses) poses.push_back(from_msg(p));
  if (poses.empty()) {
    res.ok = false;
    res.message = "no poses";
    return true;
  }
  if (const std::string bad = forecast(poses); !bad.empty()) {
    res.ok = false;
    res.message = bad;
    return true;
  }
  const ModelFacts& m = engine_->facts();
  const std::size_t v = static_cast<std::size_t>(m.voxel_count);
  std_msgs::Header h;
  h.stamp = last_stamp_.value_or(ros::Time());
  h.frame_id = params_.world_frame;
  res.forecasts.resize(poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) {
    fill_frame(res.forecasts[i], h, m, poses[i], forecast_labels_.data() + i * v);
  }
  res.ok = true;
  ++counters_.forecasts;
  return true;
}

void OccwmNode::save_snapshot() {
  if (params_.snapshot.empty()) return;
  try {
    engine_->save_snapshot(params_.snapshot);
    ++counters_.snapshots_saved;
  } catch (const std::exception& e) {
    ROS_ERROR("occwm: snapshot not saved: %s", e.what());
  }
}

std::string OccwmNode::status_json() const {
  const NodeCounters& c = counters_;
  const EngineCounts e = engine_->counts();
  char buf[1024];
  std::snprintf(
      buf, sizeof buf,
      "{\"frames_observed\": %d, \"world_steps\": %d, \"last_observe\": \"%s\", "
      "\"received\": %ld, \"observed\": %ld, \"dropped\": %ld, \"duplicated\": %ld, "
      "\"out_of_order\": %ld, \"missing_tf\": %ld, \"bad_frames\": %ld, \"forecasts\": %ld, "
      "\"snapshots_saved\": %ld, \"pose_jump_resets\": %d, \"unknown_frames_skipped\": %d, "
      "\"latency_ms\": {\"count\": %zu, \"p50\": %.3f, \"p99\": %.3f}, "
      "\"predict_ms\": {\"count\": %zu, \"p50\": %.3f, \"p99\": %.3f}}",
      e.frames_observed, e.world_steps, e.last_observe.c_str(), c.received, c.observed, c.dropped,
      c.duplicated, c.out_of_order, c.missing_tf, c.bad_frames, c.forecasts, c.snapshots_saved,
      e.pose_jump_resets, e.unknown_frames_skipped, frame_latency_.count(),
      frame_latency_.percentile(0.5), frame_latency_.percentile(0.99), predict_latency_.count(),
      predict_latency_.percentile(0.5), predict_latency_.percentile(0.99));
  return buf;
}

void OccwmNode::publish_status() {
  std_msgs::String s;
  s.data = status_json();
  status_pub_.publish(s);
}

void OccwmNode::shutdown() {
  save_snapshot();
  if (!params_.stats.empty()) {
    try {
      const std::string tmp = params_.stats + ".tmp";
      std::ofstream(tmp) << status_json() << "\n";
      std::filesystem::rename(tmp, params_.stats);
    } catch (const std::exception& e) {
      ROS_ERROR("occwm: stats not written: %s", e.what());
    }
  }
  // rosconsole is shut down with the node: the last report goes to stderr directly.
  std::fprintf(stderr, "occwm: stopped: %s\n", status_json().c_str());
}

}  // namespace occwm::ros_node
