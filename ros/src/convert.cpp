#include "convert.h"

#include <cmath>
#include <cstring>

#include <sensor_msgs/point_cloud2_iterator.h>

namespace occwm::ros_node {

Pose from_msg(const occwm_msgs::FramePose& m) {
  Pose p;
  for (std::size_t i = 0; i < 16; ++i) {
    p.cam_to_world[i] = m.cam_to_world[i];
    p.grid_to_world[i] = m.grid_to_world[i];
  }
  return p;
}

occwm_msgs::FramePose to_msg(const Pose& p) {
  occwm_msgs::FramePose m;
  for (std::size_t i = 0; i < 16; ++i) {
    m.cam_to_world[i] = p.cam_to_world[i];
    m.grid_to_world[i] = p.grid_to_world[i];
  }
  return m;
}

Matrix to_matrix(const geometry_msgs::Transform& t) {
  const double x = t.rotation.x, y = t.rotation.y, z = t.rotation.z, w = t.rotation.w;
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  const double qx = x / n, qy = y / n, qz = z / n, qw = w / n;
  return {1 - 2 * (qy * qy + qz * qz),
          2 * (qx * qy - qz * qw),
          2 * (qx * qz + qy * qw),
          t.translation.x,
          2 * (qx * qy + qz * qw),
          1 - 2 * (qx * qx + qz * qz),
          2 * (qy * qz - qx * qw),
          t.translation.y,
          2 * (qx * qz - qy * qw),
          2 * (qy * qz + qx * qw),
          1 - 2 * (qx * qx + qy * qy),
          t.translation.z,
          0,
          0,
          0,
          1};
}

geometry_msgs::Transform to_transform(const Matrix& m) {
  geometry_msgs::Transform t;
  t.translation.x = m[3];
  t.translation.y = m[7];
  t.translation.z = m[11];
  // The largest of w, x, y, z first, for accuracy.
  const double r00 = m[0], r11 = m[5], r22 = m[10], tr = r00 + r11 + r22;
  double qw, qx, qy, qz;
  if (tr > 0) {
    const double s = std::sqrt(tr + 1.0) * 2;
    qw = 0.25 * s;
    qx = (m[9] - m[6]) / s;
    qy = (m[2] - m[8]) / s;
    qz = (m[4] - m[1]) / s;
  } else if (r00 > r11 && r00 > r22) {
    const double s = std::sqrt(1.0 + r00 - r11 - r22) * 2;
    qw = (m[9] - m[6]) / s;
    qx = 0.25 * s;
    qy = (m[1] + m[4]) / s;
    qz = (m[2] + m[8]) / s;
  } else if (r11 > r22) {
    const double s = std::sqrt(1.0 + r11 - r00 - r22) * 2;
    qw = (m[2] - m[8]) / s;
    qx = (m[1] + m[4]) / s;
    qy = 0.25 * s;
    qz = (m[6] + m[9]) / s;
  } else {
    const double s = std::sqrt(1.0 + r22 - r00 - r11) * 2;
    qw = (m[4] - m[1]) / s;
    qx = (m[2] + m[8]) / s;
    qy = (m[6] + m[9]) / s;
    qz = 0.25 * s;
  }
  t.rotation.x = qx;
  t.rotation.y = qy;
  t.rotation.z = qz;
  t.rotation.w = qw;
  return t;
}

std::string check_frame(const occwm_msgs::OccupancyFrame& f, const ModelFacts& model) {
  const auto& g = model.grid;
  if (static_cast<int>(f.dims[0]) != g[0] || static_cast<int>(f.dims[1]) != g[1] ||
      static_cast<int>(f.dims[2]) != g[2]) {
    return "grid " + std::to_string(f.dims[0]) + "x" + std::to_string(f.dims[1]) + "x" +
           std::to_string(f.dims[2]) + ", the model's is " + std::to_string(g[0]) + "x" +
           std::to_string(g[1]) + "x" + std::to_string(g[2]);
  }
  if (std::fabs(f.voxel_size - model.voxel_size) > 1e-6f) {
    return "voxel size " + std::to_string(f.voxel_size) + " m, the model's is " +
           std::to_string(model.voxel_size) + " m";
  }
  const auto n = static_cast<std::size_t>(model.voxel_count);
  if (f.labels.size() != n)
    return std::to_string(f.labels.size()) + " labels, expected " + std::to_string(n);
  if (!f.in_view.empty() && f.in_view.size() != n)
    return std::to_string(f.in_view.size()) + " in_view values, expected 0 or " + std::to_string(n);
  return "";
}

void fill_frame(occwm_msgs::OccupancyFrame& out, const std_msgs::Header& header,
                const ModelFacts& model, const Pose& pose, const std::uint8_t* labels) {
  out.header = header;
  const auto& g = model.grid;
  out.dims = {static_cast<std::uint32_t>(g[0]), static_cast<std::uint32_t>(g[1]),
              static_cast<std::uint32_t>(g[2])};
  out.voxel_size = model.voxel_size;
  out.pose = to_msg(pose);
  out.labels.assign(labels, labels + model.voxel_count);
  out.in_view.clear();
}

namespace {

// Calls f(i, j, k, label) for every occupied voxel.
template <class F>
void for_occupied(const ModelFacts& model, const std::uint8_t* labels, F&& f) {
  const auto& g = model.grid;
  const int classes = model.num_classes;
  std::size_t at = 0;
  for (int i = 0; i < g[0]; ++i)
    for (int j = 0; j < g[1]; ++j)
      for (int k = 0; k < g[2]; ++k, ++at) {
        const int l = labels[at];
        if (l != 0 && l < classes) f(i, j, k, l);
      }
}

}  // namespace

void fill_cloud(sensor_msgs::PointCloud2& out, const std_msgs::Header& header,
                const ModelFacts& model, const Pose& pose, const std::uint8_t* labels) {
  std::size_t n = 0;
  for_occupied(model, labels, [&](int, int, int, int) { ++n; });
  out.header = header;
  sensor_msgs::PointCloud2Modifier mod(out);
  mod.setPointCloud2Fields(
      4, "x", 1, sensor_msgs::PointField::FLOAT32, "y", 1, sensor_msgs::PointField::FLOAT32, "z", 1,
      sensor_msgs::PointField::FLOAT32, "label", 1, sensor_msgs::PointField::UINT8);
  mod.resize(n);
  out.height = 1;
  out.width = static_cast<std::uint32_t>(n);
  out.is_dense = true;
  sensor_msgs::PointCloud2Iterator<float> x(out, "x"), y(out, "y"), z(out, "z");
  sensor_msgs::PointCloud2Iterator<std::uint8_t> lab(out, "label");
  const double s = static_cast<double>(model.voxel_size);
  const auto& m = pose.grid_to_world;
  for_occupied(model, labels, [&](int i, int j, int k, int l) {
    const double gx = (i + 0.5) * s, gy = (j + 0.5) * s, gz = (k + 0.5) * s;
    *x = static_cast<float>(m[0] * gx + m[1] * gy + m[2] * gz + m[3]);
    *y = static_cast<float>(m[4] * gx + m[5] * gy + m[6] * gz + m[7]);
    *z = static_cast<float>(m[8] * gx + m[9] * gy + m[10] * gz + m[11]);
    *lab = static_cast<std::uint8_t>(l);
    ++x, ++y, ++z, ++lab;
  });
}

void fill_markers(visualization_msgs::MarkerArray& out, const std_msgs::Header& header,
                  const ModelFacts& model, const Pose& pose, const std::uint8_t* labels,
                  const std::string& ns) {
  const int classes = model.num_classes;
  out.markers.resize(static_cast<std::size_t>(classes > 1 ? classes - 1 : 0));
  const geometry_msgs::Transform t = to_transform(pose.grid_to_world);
  const float s = model.voxel_size;
  for (int c = 1; c < classes; ++c) {
    visualization_msgs::Marker& mk = out.markers[static_cast<std::size_t>(c - 1)];
    mk.header = header;
    mk.ns = ns;
    mk.id = c;
    mk.type = visualization_msgs::Marker::CUBE_LIST;
    mk.action = visualization_msgs::Marker::ADD;
    mk.pose.position.x = t.translation.x;
    mk.pose.position.y = t.translation.y;
    mk.pose.position.z = t.translation.z;
    mk.pose.orientation = t.rotation;
    mk.scale.x = mk.scale.y = mk.scale.z = s;
    const std::array<std::uint8_t, 3> rgb = model.colours[static_cast<std::size_t>(c)];
    mk.color.r = static_cast<float>(rgb[0]) / 255.0f;
    mk.color.g = static_cast<float>(rgb[1]) / 255.0f;
    mk.color.b = static_cast<float>(rgb[2]) / 255.0f;
    mk.color.a = 1.0f;
    mk.points.clear();
  }
  for_occupied(model, labels, [&](int i, int j, int k, int l) {
    geometry_msgs::Point p;
    p.x = (i + 0.5) * static_cast<double>(s);
    p.y = (j + 0.5) * static_cast<double>(s);
    p.z = (k + 0.5) * static_cast<double>(s);
    out.markers[static_cast<std::size_t>(l - 1)].points.push_back(p);
  });
}

}  // namespace occwm::ros_node
