// Tracks one object through a FoundationPose / YCBInEOAT-style folder (rgb/, depth/, masks/,
// cam_K.txt) and prints one 4x4 cam_from_model pose (metres) per frame.
//   track_video SEQUENCE_DIR MESH [MESH_TO_MODEL.json]
// Without MESH_TO_MODEL the mesh is metric CAD in metres; with it, a generated mesh whose
// similarity into the model frame the JSON gives. Frames without a mask get predicted masks.
#include <charconv>
#include <cstdio>
#include <filesystem>

#include "grcpose/grcpose.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s SEQUENCE_DIR MESH [MESH_TO_MODEL.json]\n", argv[0]);
    return 2;
  }
  try {
    const grcpose::YcbInEoatSequence seq = grcpose::OpenYcbInEoat(argv[1]);
    grcpose::ObjectModelOptions model_options;
    model_options.kind = argc > 3 ? grcpose::MeshKind::kGenerated : grcpose::MeshKind::kMetricCad;
    if (argc > 3) model_options.model_from_mesh = grcpose::ReadSimilarityJson(argv[3]);
    const auto model = grcpose::ObjectModel::FromMesh(argv[2], model_options);
    grcpose::TrackerOptions base;
    base.frame.top_k = model->metric() ? 128 : 64;  // the paper's K
    grcpose::Tracker tracker(
        model, grcpose::DeriveTrackerOptions(*model, grcpose::DepthKind::kMeasured, base));
    for (size_t k = 0; k < seq.frame_ids.size(); ++k) {
      grcpose::FrameInput frame;
      frame.frame_index = static_cast<int>(k);
      frame.bgr = grcpose::ReadColorImage(seq.RgbPath(k));
      frame.camera = grcpose::PinholeCamera::FromK(seq.K, frame.bgr.cols, frame.bgr.rows);
      if (std::filesystem::exists(seq.DepthPath(k))) {
        frame.depth = grcpose::ReadDepthImage(seq.DepthPath(k), 1.0, frame.bgr.size());
        frame.depth_kind = grcpose::DepthKind::kMeasured;
      }
      if (std::filesystem::exists(seq.MaskPath(k))) {
        frame.mask = grcpose::ReadMaskImage(seq.MaskPath(k), frame.bgr.size());
      }
      const grcpose::StepResult r = tracker.Step(frame);
      const grcpose::Mat4 pose = model->CamFromModel(r.cam_from_obj).ToMatrix();
      std::printf("%s", seq.frame_ids[k].c_str());
      for (int i = 0; i < 16; ++i) {
        char text[32];
        const auto end = std::to_chars(text, text + sizeof(text), pose(i / 4, i % 4)).ptr;
        std::printf(" %.*s", static_cast<int>(end - text), text);
      }
      std::printf(" %.3f\n", r.confidence);
    }
  } catch (const grcpose::InputError& e) {
    std::fprintf(stderr, "track_video: error: %s\n", e.what());
    return 2;
  }
  return 0;
}
