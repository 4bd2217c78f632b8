#pragma once

// grcpose: prior-free 6D object pose tracking (GRC-Pose). The one header a user includes; the
// headers it includes are the public API, every other header of the installed tree is internal
// and may change without notice (docs/ARCHITECTURE.md, "Public surface").
//
//   auto model = grcpose::ObjectModel::FromMesh("mesh.ply", {});             // once per object
//   grcpose::Tracker tracker(model, grcpose::DeriveTrackerOptions(*model,
//   grcpose::DepthKind::kMeasured, {})); for (each frame) {
//     grcpose::FrameInput frame;   // bgr, depth (metres), mask (empty: predicted), camera
//     const grcpose::StepResult r = tracker.Step(frame);
//     Sim3d cam_from_model = model->CamFromModel(r.cam_from_obj);
//   }

#include "grcpose/core/error.h"            // InputError, OptionsError
#include "grcpose/geometry/camera.h"       // PinholeCamera
#include "grcpose/geometry/sim3.h"         // Sim3d, Mat3, Vec3
#include "grcpose/io/image_io.h"           // ReadColorImage, ReadDepthImage, ReadMaskImage
#include "grcpose/io/ycbineoat.h"          // OpenYcbInEoat (FoundationPose-style folders)
#include "grcpose/track/depth_scale.h"     // ProxyDepthScale (metric poses on proxy depth)
#include "grcpose/track/mask_predictor.h"  // MaskSource
#include "grcpose/track/multi_tracker.h"   // MultiTracker
#include "grcpose/track/object_model.h"    // ObjectModel, ObjectModelOptions, DeriveTrackerOptions
#include "grcpose/track/observation.h"     // FrameInput, DepthKind
#include "grcpose/track/tracker.h"         // Tracker, TrackerOptions, StepResult, SequenceResult
