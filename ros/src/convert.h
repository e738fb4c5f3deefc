// Conversions between occwm's types and the node's ROS messages: poses, tf transforms, the
// occupancy frame, and the forecast as a PointCloud2 (x, y, z, label) and an RViz MarkerArray
// (one cube list per class, in the model's class colours).
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include <geometry_msgs/Transform.h>
#include <occwm_msgs/FramePose.h>
#include <occwm_msgs/OccupancyFrame.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Header.h>
#include <visualization_msgs/MarkerArray.h>

#include "engine.h"

namespace occwm::ros_node {

Pose from_msg(const occwm_msgs::FramePose& m);
occwm_msgs::FramePose to_msg(const Pose& p);

// A rigid tf transform as a row-major 4x4 and back (the rotation through its quaternion).
Matrix to_matrix(const geometry_msgs::Transform& t);
geometry_msgs::Transform to_transform(const Matrix& m);

// "" when the frame fits the model (dims, voxel size, label and mask counts), else the problem.
std::string check_frame(const occwm_msgs::OccupancyFrame& f, const ModelFacts& model);

// An occupancy frame message of `labels` at `pose`.
// labels: model.voxel_count values.
void fill_frame(occwm_msgs::OccupancyFrame& out, const std_msgs::Header& header,
                const ModelFacts& model, const Pose& pose, const std::uint8_t* labels);

// The occupied voxels (class 1..K-1; 0 is empty, 255 unknown) as points in the header's frame
// (the world: voxel centres through grid_to_world): fields x, y, z (float32) and label (uint8).
void fill_cloud(sensor_msgs::PointCloud2& out, const std_msgs::Header& header,
                const ModelFacts& model, const Pose& pose, const std::uint8_t* labels);

// One CUBE_LIST marker per class 1..K-1 (ids 1..K-1 in namespace `ns`; a class without voxels
// gets an empty list), posed at grid_to_world, cubes of the voxel size in the class's colour.
void fill_markers(visualization_msgs::MarkerArray& out, const std_msgs::Header& header,
                  const ModelFacts& model, const Pose& pose, const std::uint8_t* labels,
                  const std::string& ns);

}  // namespace occwm::ros_node
