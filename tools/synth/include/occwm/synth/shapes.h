#pragma once
// 2D footprints used by layout and collision tests: axis-aligned boxes (rooms) and oriented
// rectangles (furniture), with overlap and distance queries.
#include <array>
#include <cmath>

#include <Eigen/Core>

namespace occwm::synth {

// Axis-aligned box [x0, x1] x [y0, y1] in world metres.
struct Box2 {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  [[nodiscard]] bool contains(const Eigen::Vector2d& p, double margin = 0.0) const {
    return p.x() >= x0 + margin && p.x() <= x1 - margin && p.y() >= y0 + margin &&
           p.y() <= y1 - margin;
  }
  [[nodiscard]] Box2 expanded(double m) const { return {x0 - m, y0 - m, x1 + m, y1 + m}; }
  [[nodiscard]] bool intersects(const Box2& o) const {
    return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1;
  }
  [[nodiscard]] double width() const { return x1 - x0; }
  [[nodiscard]] double depth() const { return y1 - y0; }
};

// Rotation of the plane by yaw (counter-clockwise, radians).
inline Eigen::Vector2d rotate2(const Eigen::Vector2d& v, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

// Rectangle centred at c with half sizes `half` along its own axes; the local x axis points
// along (cos yaw, sin yaw). Furniture convention: local +y is the front.
struct ORect {
  Eigen::Vector2d c{0, 0};
  Eigen::Vector2d half{0, 0};
  double yaw = 0.0;

  [[nodiscard]] Eigen::Vector2d axis_x() const { return {std::cos(yaw), std::sin(yaw)}; }
  [[nodiscard]] Eigen::Vector2d axis_y() const { return {-std::sin(yaw), std::cos(yaw)}; }
  [[nodiscard]] Eigen::Vector2d to_local(const Eigen::Vector2d& p) const {
    const Eigen::Vector2d d = p - c;
    return {d.dot(axis_x()), d.dot(axis_y())};
  }
  [[nodiscard]] bool contains(const Eigen::Vector2d& p, double margin = 0.0) const {
    const Eigen::Vector2d l = to_local(p);
    return std::abs(l.x()) <= half.x() + margin && std::abs(l.y()) <= half.y() + margin;
  }
  [[nodiscard]] std::array<Eigen::Vector2d, 4> corners() const {
    const Eigen::Vector2d ax = axis_x() * half.x(), ay = axis_y() * half.y();
    return {c - ax - ay, c + ax - ay, c + ax + ay, c - ax + ay};
  }
  [[nodiscard]] ORect expanded(double m) const { return {c, {half.x() + m, half.y() + m}, yaw}; }
  // Axis-aligned bounds.
  [[nodiscard]] Box2 bounds() const {
    const Eigen::Vector2d ax = axis_x() * half.x(), ay = axis_y() * half.y();
    const double ex = std::abs(ax.x()) + std::abs(ay.x());
    const double ey = std::abs(ax.y()) + std::abs(ay.y());
    return {c.x() - ex, c.y() - ey, c.x() + ex, c.y() + ey};
  }
  // Euclidean distance from p to the rectangle (0 inside).
  [[nodiscard]] double distance(const Eigen::Vector2d& p) const {
    const Eigen::Vector2d l = to_local(p);
    const double dx = std::max(std::abs(l.x()) - half.x(), 0.0);
    const double dy = std::max(std::abs(l.y()) - half.y(), 0.0);
    return std::hypot(dx, dy);
  }
};

// True when the two rectangles overlap by more than `tol` along every separating axis
// (separating axis test; touching counts as not overlapping when tol >= 0).
inline bool overlaps(const ORect& a, const ORect& b, double tol = 1e-9) {
  const std::array<Eigen::Vector2d, 4> axes{a.axis_x(), a.axis_y(), b.axis_x(), b.axis_y()};
  const Eigen::Vector2d d = b.c - a.c;
  for (const auto& n : axes) {
    const double ra =
        a.half.x() * std::abs(a.axis_x().dot(n)) + a.half.y() * std::abs(a.axis_y().dot(n));
    const double rb =
        b.half.x() * std::abs(b.axis_x().dot(n)) + b.half.y() * std::abs(b.axis_y().dot(n));
    if (std::abs(d.dot(n)) >= ra + rb - tol) return false;
  }
  return true;
}

}  // namespace occwm::synth
