#include "occwm/synth/trajectory.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>

#include <Eigen/Geometry>

#include "occwm/classes.h"

namespace occwm::synth {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

double wrap(double a) {
  while (a > kPi) a -= 2 * kPi;
  while (a < -kPi) a += 2 * kPi;
  return a;
}

double step_towards(double v, double target, double max_step) {
  return v + std::clamp(target - v, -max_step, max_step);
}

}  // namespace

Eigen::Matrix3d CameraPose::rotation() const {
  const Eigen::Vector3d f(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                          -std::sin(pitch));
  const Eigen::Vector3d r0(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d d0 = f.cross(r0);
  const Eigen::Vector3d r = std::cos(roll) * r0 + std::sin(roll) * d0;
  const Eigen::Vector3d d = -std::sin(roll) * r0 + std::cos(roll) * d0;
  Eigen::Matrix3d m;
  m.col(0) = r;
  m.col(1) = d;
  m.col(2) = f;
  return m;
}

Eigen::Matrix4d CameraPose::cam_to_world() const {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topLeftCorner<3, 3>() = rotation();
  t.topRightCorner<3, 1>() = position;
  return t;
}

Eigen::Vector2d CameraPose::heading() const { return {std::cos(yaw), std::sin(yaw)}; }

double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double c = std::clamp(0.5 * ((a.transpose() * b).trace() - 1.0), -1.0, 1.0);
  return std::acos(c);
}

// ---- Free space ------------------------------------------------------------------------------

FreeSpace::FreeSpace(const Room& room, const std::vector<Item>& items, double radius) {
  const Box2 bb = room.bounds();
  x0_ = bb.x0;
  y0_ = bb.y0;
  nx_ = static_cast<int>(std::ceil(bb.width() / cell_));
  ny_ = static_cast<int>(std::ceil(bb.depth() / cell_));
  const auto n = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
  clearance_.assign(n, 0.0f);
  ok_.assign(n, 0);
  std::vector<const Item*> obstacles;
  for (const auto& it : items) {
    if (it.support < 0 && it.z0 < 1.9) obstacles.push_back(&it);
  }
  std::vector<std::uint8_t> open(n, 0);
  for (int i = 0; i < nx_; ++i) {
    for (int j = 0; j < ny_; ++j) {
      const Eigen::Vector2d p = centre(i * ny_ + j);
      double c = room.clearance(p);
      for (const Item* it : obstacles) c = std::min(c, it->footprint.distance(p));
      const auto idx = static_cast<std::size_t>(i * ny_ + j);
      clearance_[idx] = static_cast<float>(c);
      open[idx] = c >= radius ? 1 : 0;
    }
  }
  // Largest 4-connected component (lowest cell index wins ties).
  std::vector<int> comp(n, -1);
  int best = -1;
  std::size_t best_size = 0;
  int ncomp = 0;
  std::vector<int> stack;
  for (std::size_t s = 0; s < n; ++s) {
    if (!open[s] || comp[s] >= 0) continue;
    std::size_t size = 0;
    stack.assign(1, static_cast<int>(s));
    comp[s] = ncomp;
    while (!stack.empty()) {
      const int c = stack.back();
      stack.pop_back();
      ++size;
      const int ci = c / ny_, cj = c % ny_;
      const int nb[4][2] = {{ci - 1, cj}, {ci + 1, cj}, {ci, cj - 1}, {ci, cj + 1}};
      for (const auto& q : nb) {
        if (q[0] < 0 || q[1] < 0 || q[0] >= nx_ || q[1] >= ny_) continue;
        const auto qi = static_cast<std::size_t>(q[0] * ny_ + q[1]);
        if (open[qi] && comp[qi] < 0) {
          comp[qi] = ncomp;
          stack.push_back(static_cast<int>(qi));
        }
      }
    }
    if (size > best_size) {
      best_size = size;
      best = ncomp;
    }
    ++ncomp;
  }
  for (std::size_t s = 0; s < n; ++s) {
    if (best >= 0 && comp[s] == best) {
      ok_[s] = 1;
      free_cells_.push_back(static_cast<int>(s));
    }
  }
}

int FreeSpace::cell_of(const Eigen::Vector2d& p) const {
  const int i = static_cast<int>(std::floor((p.x() - x0_) / cell_));
  const int j = static_cast<int>(std::floor((p.y() - y0_) / cell_));
  if (i < 0 || j < 0 || i >= nx_ || j >= ny_) return -1;
  return i * ny_ + j;
}

Eigen::Vector2d FreeSpace::centre(int c) const {
  return {x0_ + (c / ny_ + 0.5) * cell_, y0_ + (c % ny_ + 0.5) * cell_};
}

bool FreeSpace::free(const Eigen::Vector2d& p) const {
  const int c = cell_of(p);
  return c >= 0 && ok_[static_cast<std::size_t>(c)] != 0;
}

double FreeSpace::clearance(const Eigen::Vector2d& p) const {
  const int c = cell_of(p);
  if (c < 0 || !ok_[static_cast<std::size_t>(c)]) return 0.0;
  return static_cast<double>(clearance_[static_cast<std::size_t>(c)]);
}

double FreeSpace::area() const { return static_cast<double>(free_cells_.size()) * cell_ * cell_; }

bool FreeSpace::line_free(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / 0.03)));
  for (int s = 0; s <= n; ++s) {
    if (!free(a + (b - a) * (static_cast<double>(s) / n))) return false;
  }
  return true;
}

std::vector<Eigen::Vector2d> FreeSpace::path(const Eigen::Vector2d& from,
                                             const Eigen::Vector2d& to) const {
  const int s = cell_of(from), g = cell_of(to);
  if (s < 0 || g < 0 || !ok_[static_cast<std::size_t>(s)] || !ok_[static_cast<std::size_t>(g)]) {
    return {};
  }
  const auto n = ok_.size();
  std::vector<double> cost(n, std::numeric_limits<double>::infinity());
  std::vector<int> prev(n, -1);
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
  const Eigen::Vector2d goal = centre(g);
  auto h = [&](int c) { return (centre(c) - goal).norm(); };
  cost[static_cast<std::size_t>(s)] = 0.0;
  open.push({h(s), s});
  while (!open.empty()) {
    const auto [f, c] = open.top();
    open.pop();
    if (c == g) break;
    const double gc = cost[static_cast<std::size_t>(c)];
    if (f > gc + h(c) + 1e-9) continue;  // stale entry
    const int ci = c / ny_, cj = c % ny_;
    for (int di = -1; di <= 1; ++di) {
      for (int dj = -1; dj <= 1; ++dj) {
        if (di == 0 && dj == 0) continue;
        const int qi = ci + di, qj = cj + dj;
        if (qi < 0 || qj < 0 || qi >= nx_ || qj >= ny_) continue;
        const int q = qi * ny_ + qj;
        if (!ok_[static_cast<std::size_t>(q)]) continue;
        // Diagonal moves must not cut a blocked corner.
        if (di != 0 && dj != 0 &&
            (!ok_[static_cast<std::size_t>(ci * ny_ + qj)] ||
             !ok_[static_cast<std::size_t>(qi * ny_ + cj)])) {
          continue;
        }
        const double len = (di != 0 && dj != 0) ? std::numbers::sqrt2 * cell_ : cell_;
        const double cl = static_cast<double>(clearance_[static_cast<std::size_t>(q)]);
        const double penalty = 1.0 + 2.0 * std::max(0.0, 0.75 - cl) / 0.75;
        const double nc = gc + len * penalty;
        if (nc < cost[static_cast<std::size_t>(q)]) {
          cost[static_cast<std::size_t>(q)] = nc;
          prev[static_cast<std::size_t>(q)] = c;
          open.push({nc + h(q), q});
        }
      }
    }
  }
  if (prev[static_cast<std::size_t>(g)] < 0 && g != s) return {};
  std::vector<Eigen::Vector2d> cells_path;
  for (int c = g; c >= 0; c = prev[static_cast<std::size_t>(c)]) cells_path.push_back(centre(c));
  std::reverse(cells_path.begin(), cells_path.end());
  cells_path.front() = from;
  if (free(to)) cells_path.back() = to;
  // String pulling: keep the farthest point still in line of sight.
  std::vector<Eigen::Vector2d> out{cells_path.front()};
  std::size_t i = 0;
  while (i + 1 < cells_path.size()) {
    std::size_t j = cells_path.size() - 1;
    while (j > i + 1 && !line_free(cells_path[i], cells_path[j])) --j;
    out.push_back(cells_path[j]);
    i = j;
  }
  return out;
}

// ---- Trajectory ------------------------------------------------------------------------------

namespace {

enum class Mode { Walk, Turn, Look };

struct Interest {
  Eigen::Vector2d c{0, 0};
  double z = 0.5, radius = 0.5, weight = 1.0;
  int visits = 0;
};

class Walker {
 public:
  Walker(const Room& room, const std::vector<Item>& items, const FreeSpace& fs, Rng& rng,
         const TrajectoryOptions& o)
      : room_(room), fs_(fs), rng_(rng), o_(o) {
    // What a person scanning the room points the camera at: the furniture.
    for (const auto& it : items) {
      if (it.support >= 0 || it.z1 < 0.3) continue;
      Interest in;
      in.c = it.footprint.c;
      in.z = 0.6 * (it.z0 + it.z1);
      in.radius = it.footprint.half.norm();
      in.weight = std::sqrt(4.0 * it.footprint.half.x() * it.footprint.half.y());
      if (it.label == to_u8(Label::Bed) || it.label == to_u8(Label::Sofa)) in.weight *= 1.5;
      interests_.push_back(in);
    }
  }

  std::vector<CameraPose> run(int frames) {
    init();
    std::vector<CameraPose> out;
    out.reserve(static_cast<std::size_t>(frames));
    double time = 0.0;
    for (int f = 0; f < frames; ++f) {
      if (f > 0) {
        step();
        time += last_dt_ * o_.nominal_gap_s;
      }
      CameraPose p;
      p.time_s = time;
      p.position = {pos_.x(), pos_.y(), height_};
      p.yaw = yaw_;
      p.pitch = pitch_;
      p.roll = roll_;
      out.push_back(p);
      visited_.push_back(pos_);
    }
    return out;
  }

 private:
  void init() {
    const auto& cells = fs_.cells();
    // Start somewhere roomy.
    Eigen::Vector2d best = fs_.centre(cells.front());
    double best_score = -1.0;
    for (int k = 0; k < 30; ++k) {
      const int c =
          cells[static_cast<std::size_t>(rng_.uniform_int(0, static_cast<int>(cells.size()) - 1))];
      const Eigen::Vector2d p = fs_.centre(c);
      const double score = std::min(fs_.clearance(p), 0.8) + rng_.uniform(0.0, 0.3);
      if (score > best_score) {
        best_score = score;
        best = p;
      }
    }
    pos_ = best;
    const Box2 bb = room_.bounds();
    const Eigen::Vector2d mid(0.5 * (bb.x0 + bb.x1), 0.5 * (bb.y0 + bb.y1));
    yaw_ = std::atan2(mid.y() - pos_.y(), mid.x() - pos_.x()) + rng_.uniform(-60, 60) * kDeg;
    base_height_ = rng_.uniform(std::max(o_.min_height, 1.2), std::min(o_.max_height, 1.5));
    height_ = base_height_;
    height_target_ = base_height_;
    pitch_ = random_pitch();
    pitch_target_ = pitch_;
    mode_ = rng_.chance(0.5) ? Mode::Look : Mode::Walk;
    start_mode();
  }

  void start_mode() {
    switch (mode_) {
      case Mode::Walk:
        if (!plan()) {
          mode_ = Mode::Turn;
          start_mode();
          return;
        }
        speed_target_ = rng_.uniform(o_.min_speed, o_.max_speed);
        break;
      case Mode::Turn:
        turn_left_ = (rng_.chance(0.5) ? 1.0 : -1.0) * rng_.uniform(40, 160) * kDeg;
        turn_rate_ = rng_.uniform(9, o_.max_yaw_rate_deg) * kDeg;
        break;
      case Mode::Look:
        look_frames_ = rng_.uniform_int(6, 14);
        look_t_ = 0;
        look_amp_ = rng_.uniform(15, 40) * kDeg;
        look_centre_ = yaw_;
        if (target_ >= 0) {
          const Interest& in = interests_[static_cast<std::size_t>(target_)];
          const Eigen::Vector2d to = in.c - pos_;
          if (to.norm() > 0.3) {
            look_centre_ = std::atan2(to.y(), to.x());
            aim_pitch(in, to.norm());
            pitch_timer_ = look_frames_;
          }
        }
        look_period_ = rng_.uniform(8, 14);
        if (target_ < 0) pitch_target_ = random_pitch();
        // Sometimes the scan sweeps the upper walls: the shallowest pitch allowed.
        if (rng_.chance(o_.look_up_p)) {
          pitch_target_ = rng_.uniform(o_.min_pitch_deg, o_.min_pitch_deg + 3) * kDeg;
          pitch_timer_ = look_frames_;
        }
        break;
    }
  }

  // Picks a piece of furniture to look at and a free spot 0.8-3.5 m from it (preferring a
  // random viewing distance of 1.2-3 m), and a path there.
  bool plan_view() {
    if (interests_.empty()) return false;
    std::vector<double> w;
    for (const auto& in : interests_) w.push_back(in.weight * (in.visits > 0 ? 0.25 : 1.0));
    const std::size_t t = rng_.weighted(w);
    const Interest& in = interests_[t];
    const auto& cells = fs_.cells();
    double best_score = -1e9;
    std::vector<Eigen::Vector2d> best_path;
    for (int k = 0; k < 40; ++k) {
      const Eigen::Vector2d g = fs_.centre(
          cells[static_cast<std::size_t>(rng_.uniform_int(0, static_cast<int>(cells.size()) - 1))]);
      const double d = (g - in.c).norm() - in.radius;
      if (d < 0.8 || d > 3.5 || (g - pos_).norm() < 0.8) continue;
      const double score = -std::abs(d - view_dist_) + rng_.uniform(0, 0.5);
      if (score <= best_score) continue;
      auto p = fs_.path(pos_, g);
      if (p.size() < 2) continue;
      best_score = score;
      best_path = std::move(p);
    }
    if (best_path.empty()) return false;
    path_ = std::move(best_path);
    seg_ = 0;
    target_ = static_cast<int>(t);
    ++interests_[t].visits;
    view_dist_ = rng_.uniform(1.0, 2.6);
    return true;
  }

  // Picks a goal far from here and from where we have been, and a path to it.
  bool plan() {
    if (rng_.chance(0.9) && plan_view()) return true;
    target_ = -1;
    const auto& cells = fs_.cells();
    double best_score = -1.0;
    std::vector<Eigen::Vector2d> best_path;
    for (int k = 0; k < 24; ++k) {
      const Eigen::Vector2d g = fs_.centre(
          cells[static_cast<std::size_t>(rng_.uniform_int(0, static_cast<int>(cells.size()) - 1))]);
      const double d = (g - pos_).norm();
      if (d < 1.0) continue;
      double novelty = 1e9;
      for (std::size_t v = 0; v < visited_.size(); v += 3) {
        novelty = std::min(novelty, (visited_[v] - g).norm());
      }
      if (visited_.empty()) novelty = d;
      const double score = std::min(d, 4.0) + 1.5 * std::min(novelty, 3.0) + rng_.uniform(0, 0.6);
      if (score <= best_score) continue;
      auto p = fs_.path(pos_, g);
      if (p.size() < 2) continue;
      best_score = score;
      best_path = std::move(p);
    }
    if (best_path.empty()) return false;
    path_ = std::move(best_path);
    seg_ = 0;
    return true;
  }

  // Point `ahead` metres further along the path from the current position.
  Eigen::Vector2d along(double ahead) const {
    Eigen::Vector2d p = pos_;
    std::size_t s = seg_;
    double left = ahead;
    while (s + 1 < path_.size()) {
      const Eigen::Vector2d q = path_[s + 1];
      const double d = (q - p).norm();
      if (d >= left) return p + (q - p) * (left / d);
      left -= d;
      p = q;
      ++s;
    }
    return p;
  }

  void advance(double dist) {
    double left = dist;
    while (seg_ + 1 < path_.size() && left > 0) {
      const Eigen::Vector2d q = path_[seg_ + 1];
      const double d = (q - pos_).norm();
      if (d > left) {
        pos_ += (q - pos_) * (left / d);
        return;
      }
      pos_ = q;
      left -= d;
      ++seg_;
    }
  }

  bool at_end() const { return seg_ + 1 >= path_.size(); }

  // A free-looking pitch: mostly shallow (walls, furniture across the room), sometimes steep.
  double random_pitch() {
    const double lo = o_.min_pitch_deg + 0.5, hi = o_.max_pitch_deg - 1;
    const double mid = lo + o_.shallow_share_span * (hi - lo);
    return (rng_.chance(0.7) ? rng_.uniform(lo, mid) : rng_.uniform(mid, hi)) * kDeg;
  }

  // Pitch that centres the item's middle height in the image, within the allowed range.
  void aim_pitch(const Interest& in, double dist) {
    const double p = std::atan2(height_ - in.z, std::max(dist, 0.3)) + 4 * kDeg;
    pitch_target_ = std::clamp(p, (o_.min_pitch_deg + 1) * kDeg, (o_.max_pitch_deg - 1) * kDeg);
  }

  // Some centimetres of hand and body motion (over a gap of dt), kept on free floor: up to
  // three random directions are tried.
  void jitter(double dt) {
    const double r = rng_.uniform(o_.hand_min, o_.hand_max) * dt;
    for (int attempt = 0; attempt < 3; ++attempt) {
      const double ang = rng_.uniform(0, 2 * kPi);
      const Eigen::Vector2d q = pos_ + Eigen::Vector2d(std::cos(ang), std::sin(ang)) * r;
      if (fs_.free(q) && fs_.line_free(pos_, q)) {
        pos_ = q;
        return;
      }
    }
  }

  void step() {
    // This frame's time gap (nominal gaps): every motion below scales with it.
    const double dt = rng_.uniform(o_.min_gap, o_.max_gap);
    last_dt_ = dt;
    // Slow drifts shared by all modes: pitch, height, roll.
    if (--pitch_timer_ <= 0) {
      pitch_target_ = random_pitch();
      pitch_timer_ = rng_.uniform_int(8, 25);
    }
    pitch_ = step_towards(pitch_, pitch_target_, 2.5 * kDeg * dt) + rng_.normal() * 0.4 * kDeg;
    pitch_ = std::clamp(pitch_, o_.min_pitch_deg * kDeg, o_.max_pitch_deg * kDeg);
    if (--height_timer_ <= 0) {
      height_target_ = base_height_ + rng_.uniform(-0.12, 0.12);
      height_timer_ = rng_.uniform_int(10, 30);
    }
    height_ = std::clamp(step_towards(height_, height_target_, 0.015 * dt) + rng_.normal() * 0.003,
                         o_.min_height, o_.max_height);
    roll_ = std::clamp(0.85 * roll_ + rng_.normal() * 0.5 * kDeg, -4 * kDeg, 4 * kDeg);
    const double max_yaw = std::min(o_.max_yaw_rate_deg * dt, o_.max_yaw_step_deg) * kDeg;

    switch (mode_) {
      case Mode::Walk: {
        if (--gaze_timer_ <= 0) {
          gaze_target_ = rng_.uniform(-55, 55) * kDeg;
          gaze_timer_ = rng_.uniform_int(6, 18);
        }
        gaze_ = step_towards(gaze_, gaze_target_, 4 * kDeg * dt);
        const Eigen::Vector2d ahead = along(0.6) - pos_;
        const double heading = ahead.norm() > 1e-6 ? std::atan2(ahead.y(), ahead.x()) : yaw_;
        double want = heading + gaze_;
        if (target_ >= 0) {
          const Interest& in = interests_[static_cast<std::size_t>(target_)];
          const Eigen::Vector2d to = in.c - pos_;
          const double at = std::atan2(to.y(), to.x());
          if (to.norm() > 0.6 && std::abs(wrap(at - heading)) < 80 * kDeg) {
            want = at + 0.3 * gaze_;
            aim_pitch(in, to.norm());
          }
        }
        yaw_ += std::clamp(wrap(want - yaw_), -max_yaw, max_yaw);
        // Slow down while the camera looks away from the walking direction.
        const double facing = std::max(0.5, std::cos(wrap(heading - yaw_)));
        speed_ = std::min(speed_ + 0.06 * dt, speed_target_ * facing);
        advance(std::clamp(speed_ * dt, 0.05, o_.max_step));
        if (at_end()) {
          const double r = rng_.uniform();
          mode_ = r < 0.5 ? Mode::Turn : (r < 0.8 ? Mode::Look : Mode::Walk);
          speed_ = 0.05;
          start_mode();
        }
        break;
      }
      case Mode::Turn: {
        const double rate = std::min(turn_rate_ * dt, max_yaw);
        const double d = std::clamp(turn_left_, -rate, rate);
        yaw_ += d;
        turn_left_ -= d;
        jitter(dt);
        if (std::abs(turn_left_) < 1e-6) {
          mode_ = rng_.chance(0.75) ? Mode::Walk : Mode::Look;
          start_mode();
        }
        break;
      }
      case Mode::Look: {
        look_t_ += dt;
        const double want = look_centre_ + look_amp_ * std::sin(2 * kPi * look_t_ / look_period_);
        yaw_ += std::clamp(wrap(want - yaw_), -max_yaw, max_yaw);
        jitter(dt);
        if (look_t_ >= look_frames_) {
          mode_ = rng_.chance(0.8) ? Mode::Walk : Mode::Turn;
          start_mode();
        }
        break;
      }
    }
    yaw_ = wrap(yaw_);
  }

  const Room& room_;
  const FreeSpace& fs_;
  Rng& rng_;
  TrajectoryOptions o_;
  Mode mode_ = Mode::Walk;
  Eigen::Vector2d pos_{0, 0};
  double yaw_ = 0, pitch_ = 0, roll_ = 0, height_ = 1.4, base_height_ = 1.4;
  double pitch_target_ = 0, height_target_ = 1.4;
  int pitch_timer_ = 0, height_timer_ = 0;
  double gaze_ = 0, gaze_target_ = 0;
  int gaze_timer_ = 0;
  double speed_ = 0.05, speed_target_ = 0.2;
  double turn_left_ = 0, turn_rate_ = 0.2;
  int look_frames_ = 0;
  double last_dt_ = 1.0;  // the last step's gap (nominal gaps)
  double look_t_ = 0;
  double look_amp_ = 0, look_centre_ = 0, look_period_ = 10;
  std::vector<Eigen::Vector2d> path_;
  std::size_t seg_ = 0;
  std::vector<Eigen::Vector2d> visited_;
  std::vector<Interest> interests_;
  int target_ = -1;
  double view_dist_ = 2.0;
};

}  // namespace

std::vector<CameraPose> make_trajectory(const Room& room, const std::vector<Item>& items, Rng& rng,
                                        int frames, const TrajectoryOptions& opts) {
  const FreeSpace fs(room, items, opts.agent_radius);
  if (fs.area() < 1.5) return {};
  Walker w(room, items, fs, rng, opts);
  return w.run(frames);
}

}  // namespace occwm::synth
