// occwm_runtime: the Python binding of the C++ runtime (pybind11).
//
//   model = occwm_runtime.Model.load("models/roboocc-aligned-small.occwm")
//   s = occwm_runtime.Session(model, threads=1, max_rollout=6)
//   s.observe(labels, (cam_to_world, grid_to_world))       # (X, Y, Z) uint8, two 4x4 matrices
//   nxt = s.predict(next_pose)                              # (X, Y, Z) uint8 classes
//   six = s.rollout([p1, p2, p3, p4, p5, p6])               # (6, X, Y, Z)
//
// Arrays cross without copies when they already have the runtime's layout (C-contiguous, the
// right dtype): inputs are read in place, outputs are written by the runtime straight into the
// returned numpy array (or into `out=`, so that a loop allocates nothing). Every step releases
// the GIL; a Session refuses to be entered by two threads at once (share the Model instead: one
// Session per thread). A failed call raises occwm_runtime.Error whose message starts with the
// Status code's name; wrong shapes / dtypes raise ValueError before the runtime is called.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "occwm/model.h"
#include "occwm/session.h"
#include "occwm/status.h"

namespace py = pybind11;

namespace occwm::python {
namespace {

// A failed Status, raised in Python as occwm_runtime.Error.
class StatusError : public std::runtime_error {
 public:
  explicit StatusError(const Status& s)
      : std::runtime_error(std::string(status_code_name(s.code())) + ": " + s.message()) {}
};

void check(const Status& s) {
  if (!s) throw StatusError(s);
}

using LabelsIn = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;
using TokensIn = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;
using MatrixIn = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::array<double, 16> matrix16(const py::handle& h, const char* what) {
  const auto m = MatrixIn::ensure(h);
  if (!m || m.size() != 16) throw py::value_error(std::string(what) + " must be a 4x4 matrix");
  std::array<double, 16> out{};
  const double* p = m.data();
  for (std::size_t i = 0; i < 16; ++i) out[i] = p[i];
  return out;
}

// A pose: a Pose object, or a (cam_to_world, grid_to_world) pair of 4x4 matrices.
FramePose pose_from(const py::handle& h) {
  if (py::isinstance<FramePose>(h)) return h.cast<FramePose>();
  if (py::isinstance<py::sequence>(h) && !py::isinstance<py::array>(h) && py::len(h) == 2) {
    const auto seq = py::reinterpret_borrow<py::sequence>(h);
    FramePose p;
    p.cam_to_world = matrix16(seq[0], "cam_to_world");
    p.grid_to_world = matrix16(seq[1], "grid_to_world");
    return p;
  }
  throw py::value_error("a pose is an occwm_runtime.Pose or a (cam_to_world, grid_to_world) pair");
}

py::array_t<double> matrix_array(const std::array<double, 16>& m) {
  py::array_t<double> a({4, 4});
  std::copy(m.begin(), m.end(), a.mutable_data());
  return a;
}

class PyModel {
 public:
  explicit PyModel(std::shared_ptr<const Model> m) : model_(std::move(m)) {
    const auto& g = model_->info().grid;
    grid_ = {g[0], g[1], g[2]};
    // The token grid is the voxel grid's x, y divided by the tokenizer's downsampling factor.
    const int tc = model_->token_count();
    for (int f = 1; f <= g[0]; ++f) {
      if (g[0] % f == 0 && g[1] % f == 0 && (g[0] / f) * (g[1] / f) == tc) {
        token_shape_ = {g[0] / f, g[1] / f};
        break;
      }
    }
    if (token_shape_[0] == 0)
      throw std::invalid_argument("token grid does not divide the voxel grid");
  }
  static std::shared_ptr<PyModel> load(const std::string& path, bool copy) {
    LoadOptions opts;
    opts.mode = copy ? LoadMode::kCopy : LoadMode::kMap;
    std::shared_ptr<const Model> m;
    {
      py::gil_scoped_release nogil;
      m = Model::load(path, opts);
    }
    return std::make_shared<PyModel>(std::move(m));
  }
  [[nodiscard]] const std::shared_ptr<const Model>& model() const { return model_; }
  [[nodiscard]] const std::array<int, 3>& grid() const { return grid_; }
  [[nodiscard]] const std::array<int, 2>& token_shape() const { return token_shape_; }
  [[nodiscard]] std::size_t voxels() const {
    return static_cast<std::size_t>(model_->voxel_count());
  }
  [[nodiscard]] std::size_t tokens() const {
    return static_cast<std::size_t>(model_->token_count());
  }

 private:
  std::shared_ptr<const Model> model_;
  std::array<int, 3> grid_{};
  std::array<int, 2> token_shape_{};
};

// Marks a Session busy for the length of a call (two threads in one Session would race).
class Entered {
 public:
  explicit Entered(std::atomic<bool>& busy) : busy_(busy) {
    if (busy_.exchange(true)) {
      throw std::runtime_error(
          "this Session is in use by another thread (use one Session per thread)");
    }
  }
  ~Entered() { busy_.store(false); }
  Entered(const Entered&) = delete;
  Entered& operator=(const Entered&) = delete;

 private:
  std::atomic<bool>& busy_;
};

class PySession {
 public:
  PySession(std::shared_ptr<PyModel> model, int threads, int max_rollout, const std::string& isa,
            const std::string& precision, std::optional<bool> world_model,
            const std::string& pose_jump, double pose_jump_translation_m,
            double pose_jump_rotation_deg, const std::string& unknown_frame)
      : model_(std::move(model)),
        session_(model_->model(),
                 fault_params(SessionParams{threads, max_rollout, parse_isa(isa),
                                            parse_precision(precision), world_model},
                              pose_jump, pose_jump_translation_m, pose_jump_rotation_deg,
                              unknown_frame)) {}

  static SessionParams fault_params(SessionParams p, const std::string& pose_jump, double metres,
                                    double degrees, const std::string& unknown_frame) {
    if (pose_jump == "reset") {
      p.pose_jump = PoseJumpPolicy::kReset;
    } else if (pose_jump == "refuse") {
      p.pose_jump = PoseJumpPolicy::kRefuse;
    } else if (pose_jump == "ignore") {
      p.pose_jump = PoseJumpPolicy::kIgnore;
    } else {
      throw py::value_error("pose_jump must be 'reset', 'refuse' or 'ignore', got '" + pose_jump +
                            "'");
    }
    if (unknown_frame == "skip") {
      p.unknown_frame = UnknownFramePolicy::kSkip;
    } else if (unknown_frame == "observe") {
      p.unknown_frame = UnknownFramePolicy::kObserve;
    } else {
      throw py::value_error("unknown_frame must be 'skip' or 'observe', got '" + unknown_frame +
                            "'");
    }
    p.pose_jump_translation_m = metres;
    p.pose_jump_rotation_deg = degrees;
    return p;
  }

  void observe(const LabelsIn& labels, const py::handle& pose) {
    const auto in = labels_view(labels, 1, "labels");
    const FramePose p = pose_from(pose);
    Entered e(busy_);
    Status s;
    {
      py::gil_scoped_release nogil;
      s = session_.observe(in, p);
    }
    check(s);
  }

  void observe_tokens(const TokensIn& tokens, const py::handle& pose) {
    const auto in = tokens_view(tokens, 1, "tokens");
    const FramePose p = pose_from(pose);
    Entered e(busy_);
    Status s;
    {
      py::gil_scoped_release nogil;
      s = session_.observe_tokens(in, p);
    }
    check(s);
  }

  py::object predict(const py::handle& pose, const py::object& out, bool want_tokens) {
    const FramePose p = pose_from(pose);
    auto labels = output_labels(out, 0);
    py::array_t<std::int32_t> tokens;
    ForecastBuffers buf;
    buf.labels = std::span<std::uint8_t>(labels.mutable_data(), model_->voxels());
    if (want_tokens) {
      tokens = py::array_t<std::int32_t>(
          std::vector<py::ssize_t>{model_->token_shape()[0], model_->token_shape()[1]});
      buf.tokens = std::span<std::int32_t>(tokens.mutable_data(), model_->tokens());
    }
    Entered e(busy_);
    Status s;
    {
      py::gil_scoped_release nogil;
      s = session_.predict(p, buf);
    }
    check(s);
    if (want_tokens) return py::make_tuple(labels, tokens);
    return labels;
  }

  py::object rollout(const py::sequence& poses, const py::object& out, bool want_tokens) {
    std::vector<FramePose> future;
    future.reserve(py::len(poses));
    for (const auto& h : poses) future.push_back(pose_from(h));
    if (future.empty()) throw py::value_error("rollout needs at least one pose");
    const auto k = static_cast<py::ssize_t>(future.size());
    auto labels = output_labels(out, k);
    py::array_t<std::int32_t> tokens;
    ForecastBuffers buf;
    buf.labels = std::span<std::uint8_t>(labels.mutable_data(), future.size() * model_->voxels());
    if (want_tokens) {
      tokens = py::array_t<std::int32_t>(
          std::vector<py::ssize_t>{k, model_->token_shape()[0], model_->token_shape()[1]});
      buf.tokens = std::span<std::int32_t>(tokens.mutable_data(), future.size() * model_->tokens());
    }
    Entered e(busy_);
    Status s;
    {
      py::gil_scoped_release nogil;
      s = session_.rollout(future, buf);
    }
    check(s);
    if (want_tokens) return py::make_tuple(labels, tokens);
    return labels;
  }

  py::array_t<std::int32_t> encode(const LabelsIn& labels) {
    const auto in = labels_view(labels, 1, "labels");
    py::array_t<std::int32_t> tokens(
        std::vector<py::ssize_t>{model_->token_shape()[0], model_->token_shape()[1]});
    const std::span<std::int32_t> outs(tokens.mutable_data(), model_->tokens());
    Entered e(busy_);
    Status s;
    {
      py::gil_scoped_release nogil;
      s = session_.encode(in, outs);
    }
    check(s);
    return tokens;
  }

  py::array_t<std::uint8_t> decode(const TokensIn& tokens) {
    const auto in = tokens_view(tokens, 1, "tokens");
    auto labels = grid_array(0);
    const std::span<std::uint8_t> outs(labels.mutable_data(), model_->voxels());
    Entered e(busy_);
    Status s;
    {
      py::gil_scoped_release nogil;
      s = session_.decode(in, outs);
    }
    check(s);
    return labels;
  }

  void reset() {
    Entered e(busy_);
    session_.reset();
  }
  // The snapshot as bytes (path None) or written atomically to `path`.
  py::object save_snapshot(const py::object& path) {
    Entered e(busy_);
    if (path.is_none()) {
      std::vector<std::uint8_t> bytes;
      {
        py::gil_scoped_release nogil;
        bytes = session_.save_snapshot();
      }
      return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    }
    const std::string p = py::str(path);
    {
      py::gil_scoped_release nogil;
      session_.save_snapshot(std::filesystem::path(p));
    }
    return py::none();
  }
  // From bytes, or from a file path (str or os.PathLike).
  void restore_snapshot(const py::object& source) {
    Entered e(busy_);
    if (py::isinstance<py::bytes>(source)) {
      const std::string bytes = source.cast<std::string>();
      py::gil_scoped_release nogil;
      session_.restore_snapshot(std::span<const std::uint8_t>(
          reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
      return;
    }
    const std::string p = py::str(source);
    py::gil_scoped_release nogil;
    session_.restore_snapshot(std::filesystem::path(p));
  }
  [[nodiscard]] int frames_observed() const { return session_.frames_observed(); }
  [[nodiscard]] const Session& session() const { return session_; }
  [[nodiscard]] int world_steps() const { return session_.world_steps(); }
  [[nodiscard]] std::size_t arena_size() const { return session_.arena_size(); }
  [[nodiscard]] int threads() const { return session_.params().threads; }
  [[nodiscard]] int max_rollout() const { return session_.params().max_rollout; }
  [[nodiscard]] bool world_model() const { return session_.runs_world_model(); }
  [[nodiscard]] std::string isa() const { return kernel_isa_name(session_.isa()); }
  [[nodiscard]] std::string precision() const { return precision_name(session_.precision()); }
  [[nodiscard]] const std::shared_ptr<PyModel>& model() const { return model_; }

 private:
  static KernelIsa parse_isa(const std::string& s) {
    if (s == "auto") return KernelIsa::kAuto;
    if (s == "portable") return KernelIsa::kPortable;
    if (s == "avx2") return KernelIsa::kAvx2;
    if (s == "avx512") return KernelIsa::kAvx512;
    throw py::value_error("isa must be auto, portable, avx2 or avx512, not \"" + s + "\"");
  }
  static Precision parse_precision(const std::string& s) {
    if (s == "auto") return Precision::kAuto;
    if (s == "fp32") return Precision::kFp32;
    if (s == "bf16") return Precision::kBf16;
    throw py::value_error("precision must be auto, fp32 or bf16, not \"" + s + "\"");
  }
  // One frame of labels: a flat array of voxel_count values or the grid's (X, Y, Z) shape.
  std::span<const std::uint8_t> labels_view(const LabelsIn& a, std::size_t frames,
                                            const char* what) const {
    const std::size_t n = frames * model_->voxels();
    if (static_cast<std::size_t>(a.size()) != n) {
      throw py::value_error(std::string(what) + ": " + std::to_string(a.size()) +
                            " values, the model's grid has " + std::to_string(n));
    }
    return {a.data(), n};
  }
  std::span<const std::int32_t> tokens_view(const TokensIn& a, std::size_t frames,
                                            const char* what) const {
    const std::size_t n = frames * model_->tokens();
    if (static_cast<std::size_t>(a.size()) != n) {
      throw py::value_error(std::string(what) + ": " + std::to_string(a.size()) +
                            " values, the model's token grid has " + std::to_string(n));
    }
    return {a.data(), n};
  }
  // A new (X, Y, Z) or (k, X, Y, Z) uint8 array.
  py::array_t<std::uint8_t> grid_array(py::ssize_t k) const {
    const auto& g = model_->grid();
    std::vector<py::ssize_t> shape{g[0], g[1], g[2]};
    if (k > 0) shape.insert(shape.begin(), k);
    return py::array_t<std::uint8_t>(shape);
  }
  // `out` when given (a writable C-contiguous uint8 array of the right size, written in place),
  // otherwise a new array.
  py::array_t<std::uint8_t> output_labels(const py::object& out, py::ssize_t k) const {
    if (out.is_none()) return grid_array(k);
    if (!py::isinstance<py::array_t<std::uint8_t>>(out)) {
      throw py::value_error("out must be a numpy uint8 array");
    }
    auto a = py::reinterpret_borrow<py::array_t<std::uint8_t>>(out);
    const std::size_t n = static_cast<std::size_t>(k > 0 ? k : 1) * model_->voxels();
    if (!(a.flags() & py::array::c_style) || !a.writeable() ||
        static_cast<std::size_t>(a.size()) != n) {
      throw py::value_error("out must be a writable C-contiguous uint8 array of " +
                            std::to_string(n) + " values");
    }
    return a;
  }

  std::shared_ptr<PyModel> model_;
  Session session_;
  std::atomic<bool> busy_{false};
};

}  // namespace
}  // namespace occwm::python

PYBIND11_MODULE(occwm_runtime, m) {
  using namespace occwm;
  using namespace occwm::python;
  m.doc() = "occwm: the C++ RoboOccWorld inference runtime (Model, Session)";
  m.attr("__version__") = OCCWM_VERSION_STRING;
  py::register_exception<StatusError>(m, "Error", PyExc_RuntimeError);

  py::class_<FramePose>(m, "Pose", "A frame's pose: two row-major 4x4 rigid transforms")
      .def(py::init([](const py::handle& c2w, const py::handle& g2w) {
             FramePose p;
             p.cam_to_world = matrix16(c2w, "cam_to_world");
             p.grid_to_world = matrix16(g2w, "grid_to_world");
             return p;
           }),
           py::arg("cam_to_world"), py::arg("grid_to_world"))
      .def_property_readonly("cam_to_world",
                             [](const FramePose& p) { return matrix_array(p.cam_to_world); })
      .def_property_readonly("grid_to_world",
                             [](const FramePose& p) { return matrix_array(p.grid_to_world); });

  py::class_<PyModel, std::shared_ptr<PyModel>>(m, "Model",
                                                "An immutable model; share it between Sessions")
      .def_static("load", &PyModel::load, py::arg("path"), py::kw_only(), py::arg("copy") = false,
                  "Load and verify a .occwm file (copy=True: read it into memory instead of "
                  "mapping it, so that the file may change afterwards)")
      .def_property_readonly("name", [](const PyModel& p) { return p.model()->info().name; })
      .def_property_readonly("preset", [](const PyModel& p) { return p.model()->info().preset; })
      .def_property_readonly("format_version",
                             [](const PyModel& p) {
                               const auto& i = p.model()->info();
                               return std::to_string(i.format_major) + "." +
                                      std::to_string(i.format_minor);
                             })
      .def_property_readonly(
          "grid",
          [](const PyModel& p) { return py::make_tuple(p.grid()[0], p.grid()[1], p.grid()[2]); })
      .def_property_readonly("voxel_size",
                             [](const PyModel& p) { return p.model()->info().voxel_size; })
      .def_property_readonly(
          "token_shape",
          [](const PyModel& p) { return py::make_tuple(p.token_shape()[0], p.token_shape()[1]); })
      .def_property_readonly("voxel_count",
                             [](const PyModel& p) { return p.model()->voxel_count(); })
      .def_property_readonly("token_count",
                             [](const PyModel& p) { return p.model()->token_count(); })
      .def_property_readonly("codebook_size",
                             [](const PyModel& p) { return p.model()->codebook_size(); })
      .def_property_readonly("num_classes",
                             [](const PyModel& p) { return p.model()->num_classes(); })
      .def_property_readonly("has_world_model",
                             [](const PyModel& p) { return p.model()->has_world_model(); })
      .def_property_readonly("history_window",
                             [](const PyModel& p) { return p.model()->history_window(); })
      .def_property_readonly("receptive_field",
                             [](const PyModel& p) { return p.model()->receptive_field(); })
      .def_property_readonly("checksum",
                             [](const PyModel& p) { return p.model()->info().checksum; })
      .def("__repr__",
           [](const PyModel& p) { return "<occwm_runtime.Model " + p.model()->info().name + ">"; });

  py::class_<PySession>(m, "Session", "One stream's state over a shared Model")
      .def(py::init<std::shared_ptr<PyModel>, int, int, const std::string&, const std::string&,
                    std::optional<bool>, const std::string&, double, double, const std::string&>(),
           py::arg("model"), py::kw_only(), py::arg("threads") = 1, py::arg("max_rollout") = 0,
           py::arg("isa") = "auto", py::arg("precision") = "auto",
           py::arg("world_model") = py::none(), py::arg("pose_jump") = "reset",
           py::arg("pose_jump_translation_m") = 1.0, py::arg("pose_jump_rotation_deg") = 60.0,
           py::arg("unknown_frame") = "skip",
           "world_model=None: what the model's forecast needs (off for a geometry head that "
           "forecasts from the warp alone); False: no world model (observe skips the world step, "
           "token outputs are refused; an aligned model's ablation); True: run it. "
           "pose_jump ('reset', 'refuse', 'ignore'): an observe whose camera moved more than "
           "pose_jump_translation_m or turned more than pose_jump_rotation_deg since the last "
           "frame; unknown_frame ('skip', 'observe'): an all-unknown frame")
      .def("observe", &PySession::observe, py::arg("labels"), py::arg("pose"),
           "Observe one frame: labels (X, Y, Z) uint8 (255 = unknown) at its pose")
      .def("observe_tokens", &PySession::observe_tokens, py::arg("tokens"), py::arg("pose"))
      .def("predict", &PySession::predict, py::arg("pose"), py::kw_only(),
           py::arg("out") = py::none(), py::arg("tokens") = false,
           "Forecast the frame at `pose`: labels (X, Y, Z), or (labels, tokens) with tokens=True")
      .def("rollout", &PySession::rollout, py::arg("poses"), py::kw_only(),
           py::arg("out") = py::none(), py::arg("tokens") = false,
           "Autoregressive forecasts at the future poses: (k, X, Y, Z)")
      .def("encode", &PySession::encode, py::arg("labels"), "labels -> codebook indices")
      .def("decode", &PySession::decode, py::arg("tokens"), "codebook indices -> labels")
      .def("reset", &PySession::reset)
      .def("save_snapshot", &PySession::save_snapshot, py::arg("path") = py::none(),
           "The committed streaming state as .occsnap bytes (path None) or written atomically "
           "to path")
      .def("restore_snapshot", &PySession::restore_snapshot, py::arg("source"),
           "Restores a snapshot from bytes or a path; RuntimeError naming the problem (and the "
           "session unchanged) for another model, world-model setting or a damaged file")
      .def_property_readonly("frames_observed", &PySession::frames_observed)
      .def_property_readonly(
          "last_observe",
          [](const PySession& p) { return observe_outcome_name(p.session().last_observe()); },
          "What the latest observe did: 'none', 'observed', 'reset-by-pose-jump', "
          "'skipped-unknown-frame'")
      .def_property_readonly(
          "faults",
          [](const PySession& p) {
            const FaultCounters f = p.session().faults();
            py::dict d;
            d["pose_jump_resets"] = f.pose_jump_resets;
            d["pose_jumps_refused"] = f.pose_jumps_refused;
            d["unknown_frames_skipped"] = f.unknown_frames_skipped;
            return d;
          },
          "Perception faults met since creation")
      .def_property_readonly("world_steps", &PySession::world_steps)
      .def_property_readonly("arena_size", &PySession::arena_size)
      .def_property_readonly("threads", &PySession::threads)
      .def_property_readonly("max_rollout", &PySession::max_rollout)
      .def_property_readonly("world_model", &PySession::world_model,
                             "Whether the session runs the world model (the setting resolved)")
      .def_property_readonly("isa", &PySession::isa)
      .def_property_readonly("precision", &PySession::precision)
      .def_property_readonly("model", &PySession::model);
}
