// The Python module `grcpose` (pybind11): ObjectModel, Tracker and a FoundationPose-style
// facade over the C++ library. Arrays are numpy; images are viewed without copies where their
// layout allows (mask, depth, BGR colour), the GIL is released inside Step.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>

#include "grcpose/grcpose.h"

namespace py = pybind11;
using namespace grcpose;

namespace {

using U8Array = py::array_t<uint8_t, py::array::c_style>;
using F32Array = py::array_t<float, py::array::c_style>;
using F64Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

[[noreturn]] void Fail(const std::string& argument, const std::string& what) {
  throw py::value_error(argument + ": " + what);
}

// A C-contiguous numpy array of exactly this dtype (no silent conversion of images).
template <typename T>
py::array_t<T, py::array::c_style> Checked(const py::object& value, const std::string& argument,
                                           const char* dtype) {
  if (!py::isinstance<py::array>(value))
    Fail(argument, std::string("expected a numpy array of ") + dtype);
  const py::array array = value.cast<py::array>();
  if (!array.dtype().is(py::dtype::of<T>())) {
    Fail(argument, std::string("dtype must be ") + dtype + ", got " +
                       py::str(array.dtype()).cast<std::string>());
  }
  return py::array_t<T, py::array::c_style>::ensure(array);
}

// The caller's own array is viewed (it outlives the step); a converted or made-contiguous
// temporary is copied before it goes away.
template <typename A>
cv::Mat ViewOrCopy(const A& checked, const py::object& original, const cv::Mat& view) {
  return checked.ptr() == original.ptr() ? view : view.clone();
}

// rgb: H x W x 3 uint8 in RGB order (as FoundationPose), or BGR with bgr=True (then no copy).
cv::Mat ColourFrom(const py::object& value, bool bgr) {
  const U8Array a = Checked<uint8_t>(value, "rgb", "uint8");
  if (a.ndim() != 3 || a.shape(2) != 3 || a.shape(0) < 1 || a.shape(1) < 1) {
    Fail("rgb", "shape must be (H, W, 3)");
  }
  const cv::Mat view(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_8UC3,
                     const_cast<uint8_t*>(a.data()));
  if (bgr) return ViewOrCopy(a, value, view);
  cv::Mat out;
  cv::cvtColor(view, out, cv::COLOR_RGB2BGR);
  return out;
}

cv::Mat DepthFrom(const py::object& value, cv::Size size) {
  if (value.is_none()) return {};
  const F32Array a = Checked<float>(value, "depth", "float32 (metres, 0 = no reading)");
  if (a.ndim() != 2 || a.shape(0) != size.height || a.shape(1) != size.width) {
    Fail("depth", "shape must be (H, W) of the colour image");
  }
  return ViewOrCopy(a, value, cv::Mat(size, CV_32F, const_cast<float*>(a.data())));
}

cv::Mat MaskFrom(const py::object& value, cv::Size size, const std::string& argument) {
  if (value.is_none()) return {};
  const bool is_bool =
      py::isinstance<py::array>(value) && value.cast<py::array>().dtype().is(py::dtype::of<bool>());
  const py::object source = is_bool ? value.attr("astype")("uint8") : value;
  const U8Array a = Checked<uint8_t>(source, argument, "uint8 or bool");
  if (a.ndim() != 2 || a.shape(0) != size.height || a.shape(1) != size.width) {
    Fail(argument, "shape must be (H, W) of the colour image");
  }
  return ViewOrCopy(a, value, cv::Mat(size, CV_8U, const_cast<uint8_t*>(a.data())));
}

PinholeCamera CameraFrom(const py::object& value, cv::Size size) {
  const F64Array k = F64Array::ensure(value);
  if (!k || k.ndim() != 2 || k.shape(0) != 3 || k.shape(1) != 3) Fail("K", "must be a 3x3 array");
  Mat3 m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = k.at(r, c);
  }
  if (!m.allFinite()) Fail("K", "has non-finite entries");
  const PinholeCamera camera = PinholeCamera::FromK(m, size.width, size.height);
  if (const std::string e = camera.Validate(); !e.empty()) Fail("K", e);
  return camera;
}

Sim3d PoseFrom(const py::object& value, const std::string& argument) {
  const F64Array a = F64Array::ensure(value);
  if (!a || a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    Fail(argument, "must be a 4x4 array");
  Mat4 m;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = a.at(r, c);
  }
  if (!m.allFinite()) Fail(argument, "has non-finite entries");
  return Sim3d::FromMatrix(m);
}

py::array_t<double> ToNumpy(const Mat4& m) {
  py::array_t<double> out({4, 4});
  auto w = out.mutable_unchecked<2>();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) w(r, c) = m(r, c);
  }
  return out;
}

DepthKind DepthKindFrom(const std::string& name) {
  if (name == "measured") return DepthKind::kMeasured;
  if (name == "proxy") return DepthKind::kProxy;
  if (name == "none") return DepthKind::kNone;
  Fail("depth", "must be 'measured', 'proxy' or 'none', got '" + name + "'");
}

// One frame's arguments, checked, as the C++ FrameInput.
FrameInput MakeFrame(int index, const py::object& rgb, const py::object& depth,
                     const py::object& mask, const py::object& K, const py::object& cam_from_world,
                     bool bgr, DepthKind depth_kind) {
  FrameInput frame;
  frame.frame_index = index;
  frame.bgr = ColourFrom(rgb, bgr);
  frame.camera = CameraFrom(K, frame.bgr.size());
  frame.depth = DepthFrom(depth, frame.bgr.size());
  frame.depth_kind = frame.depth.empty() ? DepthKind::kNone : depth_kind;
  frame.mask = MaskFrom(mask, frame.bgr.size(), "mask");
  if (!cam_from_world.is_none()) frame.cam_from_world = PoseFrom(cam_from_world, "cam_from_world");
  return frame;
}

// What Python sees of a step: poses in the model frame (4x4, metres).
struct PyStepResult {
  py::array_t<double> cam_from_obj;  // cam_from_model, rigid
  double confidence = 0;
  bool visible = false, reset = false, has_pose = false, skipped = false, mask_reliable = false;
  std::string mask_source;
  double effective_support = 0, posterior_mass = 0, seconds = 0;
  py::array_t<uint8_t> mask;
};

class PyTracker {
 public:
  PyTracker(std::shared_ptr<const ObjectModel> model, const std::string& depth, int top_k,
            int threads, bool predict_masks)
      : model_(std::move(model)), depth_kind_(DepthKindFrom(depth)) {
    if (!model_) throw py::value_error("model: None");
    TrackerOptions base;
    base.frame.top_k = top_k > 0 ? top_k : (model_->metric() ? 128 : 64);
    base.frame.num_threads = threads;
    base.predict_missing_masks = predict_masks;
    options_ = DeriveTrackerOptions(*model_, depth_kind_, base);
    tracker_ = std::make_unique<Tracker>(model_, options_);
  }

  PyStepResult Step(const py::object& rgb, const py::object& depth, const py::object& mask,
                    const py::object& K, const py::object& cam_from_world, bool bgr) {
    const FrameInput frame =
        MakeFrame(next_index_, rgb, depth, mask, K, cam_from_world, bgr, depth_kind_);
    StepResult r;
    {
      py::gil_scoped_release release;
      r = tracker_->Step(frame);
    }
    ++next_index_;
    return Convert(r);
  }

  PyStepResult Skip() { return Convert(tracker_->SkipFrame(next_index_++)); }

  py::dict Finish() const {
    SequenceResult seq;
    {
      py::gil_scoped_release release;
      seq = tracker_->Finish();
    }
    py::list smoothed, viterbi;
    for (size_t t = 0; t < seq.smoothed.size(); ++t) {
      smoothed.append(ToNumpy(model_->CamFromModel(seq.smoothed[t]).ToMatrix()));
      viterbi.append(ToNumpy(model_->CamFromModel(seq.viterbi[t]).ToMatrix()));
    }
    py::dict out;
    out["smoothed"] = smoothed;
    out["smoothed_confidence"] = seq.smoothed_confidence;
    out["viterbi"] = viterbi;
    out["viterbi_confidence"] = seq.viterbi_confidence;
    out["has_pose"] = std::vector<bool>(seq.has_pose.begin(), seq.has_pose.end());
    return out;
  }

  void Reset() { tracker_->Reset(); }
  const std::shared_ptr<const ObjectModel>& model() const { return model_; }
  DepthKind depth_kind() const { return depth_kind_; }

 private:
  PyStepResult Convert(const StepResult& r) const {
    PyStepResult out;
    out.cam_from_obj = ToNumpy(model_->CamFromModel(r.cam_from_obj).ToMatrix());
    out.confidence = r.confidence;
    out.visible = r.visible;
    out.reset = r.reset;
    out.has_pose = r.has_pose;
    out.skipped = r.skipped;
    out.mask_reliable = r.mask_reliable;
    out.mask_source = MaskSourceName(r.mask_source);
    out.effective_support = r.effective_support;
    out.posterior_mass = r.posterior_mass;
    out.seconds = r.seconds;
    if (!r.mask.empty()) {
      out.mask = py::array_t<uint8_t>({r.mask.rows, r.mask.cols});
      std::memcpy(out.mask.mutable_data(), r.mask.data, r.mask.total());
    }
    return out;
  }

  std::shared_ptr<const ObjectModel> model_;
  DepthKind depth_kind_;
  TrackerOptions options_;
  std::unique_ptr<Tracker> tracker_;
  int next_index_ = 0;
};

// FoundationPose's calls: register() on the first frame (with its mask), track_one() on the next
// ones (no mask: grcpose predicts it). Poses are 4x4 cam_from_model in metres.
class PyFoundationPoseFacade {
 public:
  PyFoundationPoseFacade(std::shared_ptr<const ObjectModel> model, const std::string& depth,
                         int threads)
      : model_(std::move(model)), depth_(depth), threads_(threads) {}

  py::array_t<double> Register(const py::object& K, const py::object& rgb, const py::object& depth,
                               const py::object& ob_mask, int iteration) {
    if (iteration < 0) Fail("iteration", "must be >= 0");
    tracker_ =
        std::make_unique<PyTracker>(model_, depth.is_none() ? "none" : depth_, 0, threads_, true);
    if (ob_mask.is_none()) Fail("ob_mask", "register() needs the first frame's object mask");
    return tracker_->Step(rgb, depth, ob_mask, K, py::none(), false).cam_from_obj;
  }

  py::array_t<double> TrackOne(const py::object& rgb, const py::object& depth, const py::object& K,
                               int iteration) {
    if (!tracker_) throw py::value_error("track_one() before register()");
    if (iteration < 0) Fail("iteration", "must be >= 0");
    return tracker_->Step(rgb, depth, py::none(), K, py::none(), false).cam_from_obj;
  }

 private:
  std::shared_ptr<const ObjectModel> model_;
  std::string depth_;
  int threads_;
  std::unique_ptr<PyTracker> tracker_;
};

std::shared_ptr<const ObjectModel> ModelFromMesh(const std::filesystem::path& path, bool metric,
                                                 const py::object& model_from_mesh,
                                                 std::optional<double> object_diameter,
                                                 uint64_t seed, int threads,
                                                 std::optional<std::filesystem::path> cache) {
  ObjectModelOptions options;
  options.cache_path = cache;
  options.kind = metric ? MeshKind::kMetricCad : MeshKind::kGenerated;
  if (py::isinstance<py::str>(model_from_mesh) ||
      py::isinstance(model_from_mesh, py::module_::import("pathlib").attr("Path"))) {
    options.model_from_mesh = ReadSimilarityJson(model_from_mesh.cast<std::filesystem::path>());
  } else if (!model_from_mesh.is_none()) {
    options.model_from_mesh = PoseFrom(model_from_mesh, "model_from_mesh");
  }
  options.object_diameter_m = object_diameter;
  options.seed = seed;
  options.descriptor_threads = threads;
  py::gil_scoped_release release;
  return ObjectModel::FromMesh(path, options);
}

py::array ImageToNumpy(const cv::Mat& m) {
  std::vector<py::ssize_t> shape = {m.rows, m.cols};
  if (m.channels() > 1) shape.push_back(m.channels());
  py::array out(m.depth() == CV_32F ? py::dtype::of<float>() : py::dtype::of<uint8_t>(), shape);
  std::memcpy(out.mutable_data(), m.data, m.total() * m.elemSize());
  return out;
}

}  // namespace

PYBIND11_MODULE(grcpose, m) {
  m.doc() = "grcpose: prior-free 6D object pose tracking (GRC-Pose) from a mesh, masks and depth";
  static py::exception<InputError> input_error(m, "InputError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      input_error(e.what());
    } catch (const OptionsError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::class_<ObjectModel, std::shared_ptr<ObjectModel>>(m, "ObjectModel")
      .def_static(
          "from_mesh",
          [](const std::filesystem::path& path, bool metric, const py::object& model_from_mesh,
             std::optional<double> object_diameter, uint64_t seed, int threads,
             std::optional<std::filesystem::path> cache) {
            return std::const_pointer_cast<ObjectModel>(ModelFromMesh(
                path, metric, model_from_mesh, object_diameter, seed, threads, cache));
          },
          py::arg("path"), py::arg("metric") = true, py::arg("model_from_mesh") = py::none(),
          py::arg("object_diameter") = py::none(), py::arg("seed") = 0, py::arg("threads") = 1,
          py::arg("cache") = py::none(),
          "Loads, onboards and renders the template bank of a mesh (once per object).\n"
          "metric: the mesh is metric CAD in metres (else a generated mesh of unknown scale);\n"
          "model_from_mesh: 4x4 similarity (or the path of a similarity JSON, as --mesh-to-model)\n"
          "into the frame poses are reported in;\n"
          "object_diameter: RGB-only scale prior in metres for a generated mesh;\n"
          "cache: a file the built model is saved to and loaded from on later runs.")
      .def_property_readonly("loaded_from_cache", &ObjectModel::loaded_from_cache)
      .def_property_readonly("build_seconds", &ObjectModel::build_seconds)
      .def_property_readonly("diameter", [](const ObjectModel& o) { return o.object().diameter_m; })
      .def_property_readonly("metric", &ObjectModel::metric);

  py::class_<PyStepResult>(m, "StepResult")
      .def_readonly("cam_from_obj", &PyStepResult::cam_from_obj, "4x4 cam_from_model, metres")
      .def_readonly("confidence", &PyStepResult::confidence)
      .def_readonly("visible", &PyStepResult::visible)
      .def_readonly("reset", &PyStepResult::reset)
      .def_readonly("has_pose", &PyStepResult::has_pose)
      .def_readonly("skipped", &PyStepResult::skipped)
      .def_readonly("mask_source", &PyStepResult::mask_source)
      .def_readonly("mask_reliable", &PyStepResult::mask_reliable)
      .def_readonly("mask", &PyStepResult::mask, "the mask used (uint8 0/255)")
      .def_readonly("effective_support", &PyStepResult::effective_support)
      .def_readonly("posterior_mass", &PyStepResult::posterior_mass)
      .def_readonly("seconds", &PyStepResult::seconds, "time inside the C++ Step");

  py::class_<PyTracker>(m, "Tracker")
      .def(py::init([](std::shared_ptr<ObjectModel> model, const std::string& depth, int top_k,
                       int threads, bool predict_masks) {
             return std::make_unique<PyTracker>(model, depth, top_k, threads, predict_masks);
           }),
           py::arg("model"), py::arg("depth") = "measured", py::arg("top_k") = 0,
           py::arg("threads") = 1, py::arg("predict_masks") = true,
           "depth: 'measured' | 'proxy' | 'none' (the scene geometry frames carry); top_k 0: the "
           "paper's K (128 metric CAD, 64 generated)")
      .def("step", &PyTracker::Step, py::arg("rgb"), py::arg("depth") = py::none(),
           py::arg("mask") = py::none(), py::arg("K"), py::arg("cam_from_world") = py::none(),
           py::arg("bgr") = false,
           "One causal step. rgb: (H, W, 3) uint8 RGB (BGR with bgr=True, no copy); depth: (H, W) "
           "float32 metres or None; mask: (H, W) uint8/bool or None (predicted); K: 3x3.")
      .def("skip", &PyTracker::Skip, "A frame whose inputs could not be read")
      .def("finish", &PyTracker::Finish, "Forward-backward smoothing and Viterbi over the bank")
      .def("reset", &PyTracker::Reset);

  py::class_<PyFoundationPoseFacade>(m, "FoundationPose")
      .def(py::init([](std::shared_ptr<ObjectModel> model, const std::string& depth, int threads) {
             return std::make_unique<PyFoundationPoseFacade>(model, depth, threads);
           }),
           py::arg("model"), py::arg("depth") = "measured", py::arg("threads") = 1)
      .def("register", &PyFoundationPoseFacade::Register, py::arg("K"), py::arg("rgb"),
           py::arg("depth"), py::arg("ob_mask"), py::arg("iteration") = 5,
           "First frame with its mask; returns the 4x4 pose (iteration: accepted for "
           "compatibility, grcpose's budget is set by its own options)")
      .def("track_one", &PyFoundationPoseFacade::TrackOne, py::arg("rgb"), py::arg("depth"),
           py::arg("K"), py::arg("iteration") = 2, "Next frame, no mask; returns the 4x4 pose");

  m.def(
      "read_rgb",
      [](const std::filesystem::path& p) {
        cv::Mat rgb;
        cv::cvtColor(ReadColorImage(p), rgb, cv::COLOR_BGR2RGB);
        return ImageToNumpy(rgb);
      },
      py::arg("path"), "A colour image as (H, W, 3) uint8 RGB");
  m.def(
      "read_depth",
      [](const std::filesystem::path& p, double depth_scale_mm) {
        return ImageToNumpy(ReadDepthImage(p, depth_scale_mm));
      },
      py::arg("path"), py::arg("depth_scale_mm") = 1.0, "A 16-bit depth PNG as float32 metres");
  m.def(
      "read_mask", [](const std::filesystem::path& p) { return ImageToNumpy(ReadMaskImage(p)); },
      py::arg("path"), "A mask PNG as uint8 0/255");
  m.def(
      "read_matrix", [](const std::filesystem::path& p) { return ToNumpy(ReadMatrix4Txt(p)); },
      py::arg("path"), "A 4x4 text matrix (cam_K.txt is read with numpy.loadtxt)");
}
