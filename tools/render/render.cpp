#include "occwm/render/render.h"
#include "occwm/geometry_eigen.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "occwm/classes.h"
#include "occwm/geometry.h"

namespace occwm::render {
namespace {

using Vec3 = Eigen::Vector3d;

constexpr Rgb kBoxColour{205, 205, 205};
constexpr Rgb kFrustumVisible{25, 25, 25};
constexpr Rgb kFrustumHidden{150, 150, 150};
constexpr Rgb kTextColour{60, 60, 60};
constexpr Rgb kSeparator{190, 190, 190};

// Fixed light, in grid coordinates (z up): from above, slightly from the default viewer's side so
// that the two visible side faces get different brightness.
const Vec3 kLight = Vec3(-0.35, -0.6, 1.0).normalized();
constexpr double kAmbient = 0.25;
constexpr double kDiffuse = 0.8;
constexpr double kOutlineFactor = 0.8;

int text_scale(int size) { return std::max(1, size / 360); }

// Orthographic view: screen x = right . (p - centre) * scale + ox, screen y likewise with -up,
// depth = toward . p (larger = closer to the viewer).
struct View {
  Vec3 right, up, toward, centre;
  double scale = 1.0, ox = 0.0, oy = 0.0;

  View(double azimuth_deg, double elevation_deg, const Vec3& c) : centre(c) {
    const double az = azimuth_deg * std::numbers::pi / 180.0;
    const double el = elevation_deg * std::numbers::pi / 180.0;
    toward = Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const Vec3 forward = -toward;
    Vec3 r = forward.cross(Vec3::UnitZ());
    if (r.norm() < 1e-9) r = Vec3::UnitX();  // looking straight down
    right = r.normalized();
    up = right.cross(forward).normalized();
  }
  [[nodiscard]] Vec3 project(const Vec3& p) const {
    const Vec3 d = p - centre;
    return {d.dot(right) * scale + ox, -d.dot(up) * scale + oy, p.dot(toward)};
  }
  [[nodiscard]] Vec3 project_dir(const Vec3& d) const {
    return {d.dot(right) * scale, -d.dot(up) * scale, d.dot(toward)};
  }
  // Chooses scale and offsets so that all points fit in a size x size panel with a margin.
  void fit(const std::vector<Vec3>& pts, int size, double margin) {
    double x0 = std::numeric_limits<double>::infinity(), y0 = x0;
    double x1 = -x0, y1 = -x0;
    for (const auto& p : pts) {
      const Vec3 d = p - centre;
      const double sx = d.dot(right), sy = -d.dot(up);
      x0 = std::min(x0, sx);
      x1 = std::max(x1, sx);
      y0 = std::min(y0, sy);
      y1 = std::max(y1, sy);
    }
    const double extent = std::max({x1 - x0, y1 - y0, 1e-6});
    scale = size * (1.0 - 2.0 * margin) / extent;
    ox = size * 0.5 - (x0 + x1) * 0.5 * scale;
    oy = size * 0.5 - (y0 + y1) * 0.5 * scale;
  }
};

struct Canvas {
  Image img;
  std::vector<float> depth;  // z-buffer: larger = closer; -inf = nothing drawn
  explicit Canvas(int size)
      : img(size, size),
        depth(static_cast<std::size_t>(size) * static_cast<std::size_t>(size),
              -std::numeric_limits<float>::infinity()) {}
};

Rgb scaled(Rgb c, double f) {
  Rgb out{};
  for (std::size_t i = 0; i < 3; ++i) {
    out[i] = static_cast<std::uint8_t>(std::clamp(std::lround(c[i] * f), 0L, 255L));
  }
  return out;
}

Rgb blend(Rgb a, Rgb b, double t) {  // (1 - t) a + t b
  Rgb out{};
  for (std::size_t i = 0; i < 3; ++i) {
    out[i] = static_cast<std::uint8_t>(std::lround(a[i] * (1.0 - t) + b[i] * t));
  }
  return out;
}

// A line from a to b (screen x, y, depth). depth_test: samples behind the z-buffer use `hidden`
// (every other run of samples, giving a dashed look); without it the line is a background layer.
void draw_line(Canvas& cv, const Vec3& a, const Vec3& b, Rgb visible, Rgb hidden, bool depth_test,
               int thickness) {
  const double len = std::max(std::abs(b.x() - a.x()), std::abs(b.y() - a.y()));
  const int steps = std::max(1, static_cast<int>(std::ceil(len * 2.0)));
  const int w = cv.img.width, h = cv.img.height;
  for (int s = 0; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    const Vec3 p = a + (b - a) * t;
    const int cx = static_cast<int>(std::floor(p.x())), cy = static_cast<int>(std::floor(p.y()));
    for (int dy = 0; dy < thickness; ++dy) {
      for (int dx = 0; dx < thickness; ++dx) {
        const int x = cx + dx - thickness / 2, y = cy + dy - thickness / 2;
        if (x < 0 || y < 0 || x >= w || y >= h) continue;
        const auto idx =
            static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
        if (!depth_test) {
          cv.img.set(x, y, visible);
          continue;
        }
        // A small tolerance keeps lines lying on a voxel face visible.
        if (p.z() >= static_cast<double>(cv.depth[idx]) - 1e-3) {
          cv.img.set(x, y, visible);
        } else if ((s / 6) % 2 == 0) {
          cv.img.set(x, y, hidden);
        }
      }
    }
  }
}

// One face direction: axis a, sign, the two in-plane axes, and precomputed screen geometry.
struct FaceDir {
  int axis = 0;
  int sign = 1;
  int b = 1, c = 2;      // in-plane axes
  bool visible = false;  // faces the viewer
  double shade = 1.0;
  Vec3 e1, e2;                      // screen-space edges (x, y, depth) for one voxel
  double inv[4]{};                  // inverse of [e1.xy e2.xy] (column-major 2x2)
  double band1 = 0.0, band2 = 0.0;  // outline width in (u, v) units
};

void draw_voxels(Canvas& cv, const GridSpec& grid, std::span<const std::uint8_t> labels,
                 const View& view, bool outlines, const std::array<bool, kMaxClasses>& hidden) {
  const int nx = grid.dims[0], ny = grid.dims[1], nz = grid.dims[2];
  const double s = static_cast<double>(grid.voxel_size);
  std::array<FaceDir, 6> faces{};
  for (int f = 0; f < 6; ++f) {
    FaceDir& fd = faces[static_cast<std::size_t>(f)];
    fd.axis = f / 2;
    fd.sign = (f % 2 == 0) ? 1 : -1;
    fd.b = (fd.axis + 1) % 3;
    fd.c = (fd.axis + 2) % 3;
    Vec3 n = Vec3::Zero();
    n[fd.axis] = fd.sign;
    fd.visible = n.dot(view.toward) > 1e-9;
    fd.shade = kAmbient + kDiffuse * std::max(0.0, n.dot(kLight));
    Vec3 eb = Vec3::Zero(), ec = Vec3::Zero();
    eb[fd.b] = s;
    ec[fd.c] = s;
    fd.e1 = view.project_dir(eb);
    fd.e2 = view.project_dir(ec);
    const double det = fd.e1.x() * fd.e2.y() - fd.e1.y() * fd.e2.x();
    if (std::abs(det) < 1e-9) {
      fd.visible = false;  // seen edge-on
      continue;
    }
    fd.inv[0] = fd.e2.y() / det;
    fd.inv[1] = -fd.e1.y() / det;
    fd.inv[2] = -fd.e2.x() / det;
    fd.inv[3] = fd.e1.x() / det;
    // Outline of about 0.8 px measured perpendicular to each edge: the parallelogram's height
    // over e1 is |det| / |e1|, so a band of 0.8 px is 0.8 |e1| / |det| in v units (and vice versa).
    const double l1 = std::hypot(fd.e1.x(), fd.e1.y()), l2 = std::hypot(fd.e2.x(), fd.e2.y());
    const double h_over_e1 = std::abs(det) / std::max(l1, 1e-9);
    const double h_over_e2 = std::abs(det) / std::max(l2, 1e-9);
    const bool big_enough = h_over_e1 >= 3.0 && h_over_e2 >= 3.0;
    fd.band1 = (outlines && big_enough) ? 0.8 / h_over_e2 : -1.0;  // u measures along e1
    fd.band2 = (outlines && big_enough) ? 0.8 / h_over_e1 : -1.0;
  }

  // Colours per class, face and outline.
  std::array<std::array<std::array<Rgb, 2>, 6>, kMaxClasses> colours{};
  for (int l = 1; l < kMaxClasses; ++l) {
    for (std::size_t f = 0; f < 6; ++f) {
      const Rgb base = scaled(class_entry(l).rgb, faces[f].shade);
      colours[static_cast<std::size_t>(l)][f] = {base, scaled(base, kOutlineFactor)};
    }
  }

  const int w = cv.img.width, h = cv.img.height;
  auto occupied = [&](int i, int j, int k) {
    if (i < 0 || j < 0 || k < 0 || i >= nx || j >= ny || k >= nz) return false;
    const std::uint8_t v = labels[grid.index(i, j, k)];
    return v != kEmpty && v < kMaxClasses && !hidden[v];
  };
  constexpr double kEps = 1e-6;
  for (int i = 0; i < nx; ++i) {
    for (int j = 0; j < ny; ++j) {
      for (int k = 0; k < nz; ++k) {
        const std::uint8_t label = labels[grid.index(i, j, k)];
        if (label == kEmpty || label >= kMaxClasses || hidden[label]) continue;
        const std::array<int, 3> ijk{i, j, k};
        for (std::size_t f = 0; f < 6; ++f) {
          const FaceDir& fd = faces[f];
          if (!fd.visible) continue;
          std::array<int, 3> nb = ijk;
          nb[static_cast<std::size_t>(fd.axis)] += fd.sign;
          if (occupied(nb[0], nb[1], nb[2])) continue;
          // Corner of the face with the minimum in-plane coordinates.
          Vec3 p0(i * s, j * s, k * s);
          if (fd.sign > 0) p0[fd.axis] += s;
          const Vec3 q0 = view.project(p0);
          const double xs[4] = {q0.x(), q0.x() + fd.e1.x(), q0.x() + fd.e2.x(),
                                q0.x() + fd.e1.x() + fd.e2.x()};
          const double ys[4] = {q0.y(), q0.y() + fd.e1.y(), q0.y() + fd.e2.y(),
                                q0.y() + fd.e1.y() + fd.e2.y()};
          const int x0 = std::max(0, static_cast<int>(std::floor(*std::min_element(xs, xs + 4))));
          const int x1 =
              std::min(w - 1, static_cast<int>(std::ceil(*std::max_element(xs, xs + 4))));
          const int y0 = std::max(0, static_cast<int>(std::floor(*std::min_element(ys, ys + 4))));
          const int y1 =
              std::min(h - 1, static_cast<int>(std::ceil(*std::max_element(ys, ys + 4))));
          const auto& col = colours[label][f];
          for (int y = y0; y <= y1; ++y) {
            const double dy = y + 0.5 - q0.y();
            for (int x = x0; x <= x1; ++x) {
              const double dx = x + 0.5 - q0.x();
              const double u = fd.inv[0] * dx + fd.inv[2] * dy;
              const double v = fd.inv[1] * dx + fd.inv[3] * dy;
              if (u < -kEps || u > 1.0 + kEps || v < -kEps || v > 1.0 + kEps) continue;
              const double d = q0.z() + u * fd.e1.z() + v * fd.e2.z();
              const auto idx = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                               static_cast<std::size_t>(x);
              if (d <= static_cast<double>(cv.depth[idx])) continue;
              cv.depth[idx] = static_cast<float>(d);
              const bool edge =
                  u < fd.band1 || u > 1.0 - fd.band1 || v < fd.band2 || v > 1.0 - fd.band2;
              cv.img.set(x, y, col[edge ? 1 : 0]);
            }
          }
        }
      }
    }
  }
}

// Camera frustum corners in grid coordinates: [0] = centre, [1..4] = image corners at `depth`.
std::array<Vec3, 5> frustum_points(const Frame& f, double depth) {
  const Eigen::Matrix4d cam_in_grid =
      rigid_inverse(to_eigen(f.grid_to_world)) * to_eigen(f.cam_to_world);
  const auto& k = f.intrinsics;
  std::array<Vec3, 5> out;
  out[0] = cam_in_grid.topRightCorner<3, 1>();
  const double us[4] = {0.0, static_cast<double>(k.width), static_cast<double>(k.width), 0.0};
  const double vs[4] = {0.0, 0.0, static_cast<double>(k.height), static_cast<double>(k.height)};
  for (std::size_t c = 0; c < 4; ++c) {
    const double fx = static_cast<double>(k.fx), fy = static_cast<double>(k.fy);
    const double cx = static_cast<double>(k.cx), cy = static_cast<double>(k.cy);
    const Eigen::Vector4d ray((us[c] - cx) / fx * depth, (vs[c] - cy) / fy * depth, depth, 1.0);
    out[c + 1] = (cam_in_grid * ray).head<3>();
  }
  return out;
}

void draw_legend(Image& img, int size, int classes) {
  const int sc = text_scale(size);
  const int row = 9 * sc, pad = 3 * sc;
  const int width = pad * 2 + 9 * sc + 6 * sc * 9;
  const int height = pad * 2 + row * (classes - 1);
  for (int y = 0; y < height && y < img.height; ++y) {
    for (int x = 0; x < width && x < img.width; ++x) {
      img.set(x, y, blend(img.pixel(x, y), kBackground, 0.75));
    }
  }
  for (int c = 1; c < classes; ++c) {
    const int y = pad + (c - 1) * row;
    for (int dy = 0; dy < 7 * sc; ++dy) {
      for (int dx = 0; dx < 7 * sc; ++dx) img.set(pad + dx, y + dy, class_entry(c).rgb);
    }
    draw_text(img, pad + 9 * sc, y, class_entry(c).name, kTextColour, sc);
  }
}

}  // namespace

Image::Image(int w, int h, Rgb fill) : width(w), height(h) {
  if (w < 0 || h < 0) throw std::invalid_argument("render: negative image size");
  rgb.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);
  for (std::size_t p = 0; p < rgb.size(); p += 3) {
    rgb[p] = fill[0];
    rgb[p + 1] = fill[1];
    rgb[p + 2] = fill[2];
  }
}

Rgb Image::pixel(int x, int y) const {
  const std::size_t p = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                         static_cast<std::size_t>(x)) *
                        3;
  return {rgb[p], rgb[p + 1], rgb[p + 2]};
}

void Image::set(int x, int y, Rgb c) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  const std::size_t p = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                         static_cast<std::size_t>(x)) *
                        3;
  rgb[p] = c[0];
  rgb[p + 1] = c[1];
  rgb[p + 2] = c[2];
}

Image render_frame(const GridSpec& grid, const Frame& frame, const RenderOptions& opts) {
  if (opts.size < 16 || opts.size > 8192) {
    throw std::invalid_argument("render: size " + std::to_string(opts.size) +
                                " is outside 16..8192");
  }
  if (frame.labels.size() != grid.voxel_count()) {
    throw std::invalid_argument("render: frame " + std::to_string(frame.index) + " has " +
                                std::to_string(frame.labels.size()) + " labels, grid needs " +
                                std::to_string(grid.voxel_count()));
  }
  const Vec3 extent(grid.dims[0] * static_cast<double>(grid.voxel_size),
                    grid.dims[1] * static_cast<double>(grid.voxel_size),
                    grid.dims[2] * static_cast<double>(grid.voxel_size));
  std::vector<Vec3> box;
  for (int c = 0; c < 8; ++c) {
    box.emplace_back((c & 1) ? extent.x() : 0.0, (c & 2) ? extent.y() : 0.0,
                     (c & 4) ? extent.z() : 0.0);
  }
  std::vector<Vec3> fit_pts = box;
  std::array<Vec3, 5> fr{};
  if (opts.frustum) {
    fr = frustum_points(frame, opts.frustum_depth);
    fit_pts.insert(fit_pts.end(), fr.begin(), fr.end());
  }
  Vec3 lo = fit_pts.front(), hi = fit_pts.front();
  for (const auto& p : fit_pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  View view(opts.azimuth_deg, opts.elevation_deg, (lo + hi) * 0.5);
  view.fit(fit_pts, opts.size, 0.05);

  Canvas cv(opts.size);
  const int thick = std::max(1, opts.size / 400);
  if (opts.box) {
    for (int a = 0; a < 8; ++a) {
      for (int bit = 1; bit < 8; bit <<= 1) {
        if (a & bit) continue;
        draw_line(cv, view.project(box[static_cast<std::size_t>(a)]),
                  view.project(box[static_cast<std::size_t>(a | bit)]), kBoxColour, kBoxColour,
                  false, thick);
      }
    }
  }
  draw_voxels(cv, grid, frame.labels, view, opts.outlines, opts.hidden);
  if (opts.frustum) {
    std::array<Vec3, 5> q{};
    for (std::size_t i = 0; i < 5; ++i) q[i] = view.project(fr[i]);
    for (std::size_t c = 1; c <= 4; ++c) {
      draw_line(cv, q[0], q[c], kFrustumVisible, kFrustumHidden, true, thick);
      draw_line(cv, q[c], q[c % 4 + 1], kFrustumVisible, kFrustumHidden, true, thick);
    }
  }
  if (opts.labels) {
    const int sc = text_scale(opts.size);
    draw_text(cv.img, 4 * sc, opts.size - 11 * sc, "frame " + std::to_string(frame.index),
              kTextColour, sc);
  }
  if (opts.legend) draw_legend(cv.img, opts.size, std::clamp(opts.classes, 2, kMaxClasses));
  return std::move(cv.img);
}

Image render_frames(const Sequence& seq, std::span<const std::size_t> positions,
                    const RenderOptions& opts, const std::string& name) {
  if (positions.empty()) throw std::invalid_argument("render: no frames to render");
  for (const std::size_t p : positions) {
    if (p >= seq.frames.size()) {
      throw std::out_of_range(name + ": frame " + std::to_string(p) +
                              " requested, the sequence has " + std::to_string(seq.frames.size()) +
                              " frames (0.." +
                              std::to_string(static_cast<long long>(seq.frames.size()) - 1) + ")");
    }
  }
  const int n = static_cast<int>(positions.size());
  if (static_cast<long long>(n) * opts.size > 65536) {
    throw std::invalid_argument("render: " + std::to_string(n) + " panels of " +
                                std::to_string(opts.size) + " px make too wide an image");
  }
  Image out(n * opts.size, opts.size);
  for (int f = 0; f < n; ++f) {
    RenderOptions o = opts;
    o.classes = std::max(opts.classes, class_count(seq));
    o.legend = opts.legend && f == 0;
    const Image panel =
        render_frame(seq.grid, seq.frames[positions[static_cast<std::size_t>(f)]], o);
    for (int y = 0; y < opts.size; ++y) {
      const auto src = static_cast<std::size_t>(y) * static_cast<std::size_t>(opts.size) * 3;
      const auto dst = (static_cast<std::size_t>(y) * static_cast<std::size_t>(out.width) +
                        static_cast<std::size_t>(f) * static_cast<std::size_t>(opts.size)) *
                       3;
      std::copy_n(panel.rgb.begin() + static_cast<std::ptrdiff_t>(src),
                  static_cast<std::ptrdiff_t>(opts.size) * 3,
                  out.rgb.begin() + static_cast<std::ptrdiff_t>(dst));
    }
    if (f > 0) {
      for (int y = 0; y < opts.size; ++y) out.set(f * opts.size, y, kSeparator);
    }
  }
  return out;
}

}  // namespace occwm::render
