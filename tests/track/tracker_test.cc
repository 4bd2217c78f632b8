#include "grcpose/track/tracker.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <set>

#include "grcpose/core/error.h"
#include "grcpose/features/descriptor.h"
#include "grcpose/features/template_bank.h"
#include "testing/testing.h"
#include "track/track_testing.h"

namespace grcpose {
namespace {

Sim3d PoseAt(int t) {
  Sim3d p;
  p.rotation = So3Exp(Vec3(0.3 + 0.05 * t, -0.5 + 0.03 * t, 0.2));
  p.translation = Vec3(0.01 * std::sin(0.2 * t), -0.01, 0.55 + 0.002 * t);
  return p;
}

class TrackerTest : public ::testing::TestWithParam<DepthKind> {
 protected:
  void SetUp() override {
    Rng rng(3);
    mesh_ = testing::MakeTexturedBox(rng, Vec3(0.08, 0.12, 0.05));
    object_ = testing::OnboardTestObject(mesh_);
    bank_ = TemplateBank::Build(object_, extractor_);
  }
  Mesh mesh_;
  OnboardedObject object_;
  BuiltinDescriptorExtractor extractor_;
  TemplateBank bank_;
};

TEST_P(TrackerTest, SurvivesFullOcclusionAndReacquiresWithinThreeFrames) {
  TrackerOptions options;
  options.frame.top_k = 24;
  Tracker tracker(options, object_, bank_, extractor_);
  const PinholeCamera camera = testing::TestCamera();
  const int occluded_from = 6, occluded_to = 10;  // frames 6..9 fully hidden
  std::vector<StepResult> steps;
  for (int t = 0; t < 14; ++t) {
    FrameInput frame = testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, GetParam());
    if (t >= occluded_from && t < occluded_to) {
      frame.mask.setTo(0);
      frame.bgr.setTo(cv::Scalar(40, 160, 40));
      if (!frame.depth.empty()) frame.depth.setTo(0.25f);
    }
    steps.push_back(tracker.Step(frame));
    const StepResult& s = steps.back();
    ASSERT_TRUE(s.cam_from_obj.AllFinite()) << "frame " << t;
    ASSERT_TRUE(std::isfinite(s.confidence));
    ASSERT_GE(s.confidence, 0.0);
    ASSERT_LE(s.confidence, 1.0);
  }
  for (int t = occluded_from; t < occluded_to; ++t) {
    EXPECT_FALSE(steps[t].visible);
    EXPECT_LT(steps[t].confidence, 0.1);
    EXPECT_TRUE(steps[t].has_pose);
  }
  // Correct before the occlusion and again within 3 frames of reappearance.
  const Sim3d obj_from_mesh = object_.obj_from_mesh;
  auto error_deg = [&](int t) {
    return RotationDistance(steps[t].cam_from_obj, PoseAt(t) * obj_from_mesh.Inverse()) * 180 /
           M_PI;
  };
  auto error_m = [&](int t) {
    return TranslationDistance(steps[t].cam_from_obj, PoseAt(t) * obj_from_mesh.Inverse());
  };
  // RGB only, the ~60 px object at 320x240 pins rotation to about a dozen degrees.
  const bool rgb_only = GetParam() == DepthKind::kNone;
  const double trans_tol = rgb_only ? 0.04 : 0.015;
  const double rot_tol_deg = rgb_only ? 16.0 : 12.0;
  for (int t = 1; t < occluded_from; ++t) {
    EXPECT_LT(error_deg(t), rot_tol_deg) << "frame " << t;
    EXPECT_LT(error_m(t), trans_tol) << "frame " << t;
  }
  for (int t = occluded_to + 2; t < 14; ++t) {
    EXPECT_LT(error_deg(t), rot_tol_deg) << "frame " << t;
    EXPECT_LT(error_m(t), trans_tol) << "frame " << t;
    EXPECT_GT(steps[t].confidence, 0.1) << "frame " << t;
  }
  const SequenceResult seq = tracker.Finish();
  ASSERT_EQ(seq.smoothed.size(), steps.size());
  for (size_t t = 0; t < seq.smoothed.size(); ++t) {
    EXPECT_TRUE(seq.smoothed[t].AllFinite());
    EXPECT_TRUE(seq.viterbi[t].AllFinite());
  }
}

// The object slides at 8 mm per frame and is hidden for frames 6-9: while it is unseen the
// track moves on at its velocity (coast_frames), instead of waiting where it was last seen.
TEST_P(TrackerTest, CoastsThroughAnOcclusionAtTheObjectsVelocity) {
  const auto pose_at = [](int t) {
    Sim3d p = PoseAt(0);
    p.translation += Vec3(0.008 * t, 0, 0);
    return p;
  };
  const PinholeCamera camera = testing::TestCamera();
  const int hidden_from = 6, hidden_to = 10;
  double error_at_last_hidden[2] = {0, 0};
  for (const int coast_frames : {0, 10}) {
    TrackerOptions options;
    options.frame.top_k = 24;
    options.coast_frames = coast_frames;
    Tracker tracker(options, object_, bank_, extractor_);
    for (int t = 0; t < hidden_to; ++t) {
      FrameInput frame = testing::RenderTestFrame(mesh_, pose_at(t), camera, t, GetParam());
      if (t >= hidden_from) {
        frame.mask.setTo(0);
        frame.bgr.setTo(cv::Scalar(40, 160, 40));
        if (!frame.depth.empty()) frame.depth.setTo(0.25f);
      }
      const StepResult s = tracker.Step(frame);
      ASSERT_TRUE(s.cam_from_obj.AllFinite()) << "frame " << t;
      EXPECT_EQ(s.coasting, coast_frames > 0 && t >= hidden_from) << "frame " << t;
      if (t == hidden_to - 1) {
        error_at_last_hidden[coast_frames > 0] =
            TranslationDistance(s.cam_from_obj, pose_at(t) * object_.obj_from_mesh.Inverse());
      }
    }
  }
  // Standing still, it is 4 x 8 mm behind; coasting, within the velocity's error.
  EXPECT_GT(error_at_last_hidden[0], 0.025);
  EXPECT_LT(error_at_last_hidden[1], 0.5 * error_at_last_hidden[0]);
}

// An occluder (green, no mask) covers the right half of the object's mask and everything
// right of it.
void HideRightHalf(FrameInput& frame) {
  const cv::Rect box = cv::boundingRect(frame.mask);
  const cv::Rect right(box.x + box.width / 2, 0, frame.mask.cols - box.x - box.width / 2,
                       frame.mask.rows);
  frame.mask(right).setTo(0);
  frame.bgr(right).setTo(cv::Scalar(40, 160, 40));
}

// RGB only, an occluder covers the right half of a static object from frame 5 on: the tracker
// marks the hidden half (StepResult::occlusion_hint) and keeps the object's distance, instead of
// fitting the half mask with a farther object.
TEST_F(TrackerTest, MarksAnOccluderThatCutsTheMaskRgbOnly) {
  TrackerOptions options;
  options.frame.top_k = 24;
  Tracker tracker(options, object_, bank_, extractor_);
  const PinholeCamera camera = testing::TestCamera();
  const Sim3d truth = PoseAt(0);
  const Sim3d truth_in_obj = truth * object_.obj_from_mesh.Inverse();
  for (int t = 0; t < 10; ++t) {
    FrameInput frame = testing::RenderTestFrame(mesh_, truth, camera, t, DepthKind::kNone);
    if (t >= 5) {
      HideRightHalf(frame);
    }
    const StepResult s = tracker.Step(frame);
    ASSERT_TRUE(s.cam_from_obj.AllFinite());
    if (t < 5) {
      EXPECT_FALSE(s.occlusion_hint) << "frame " << t;
    }
    if (t >= 5) {
      EXPECT_TRUE(s.occlusion_hint) << "frame " << t;
      EXPECT_NEAR(s.cam_from_obj.translation.z() / truth_in_obj.translation.z(), 1.0, 0.08)
          << "frame " << t;
    }
  }
}

// RGB only, the object is hidden for three frames, in which it turns back, and reappears half
// covered by an occluder, about 4 cm from where coasting puts it: H_prop moves to the placement of
// the predicted silhouette that holds the mask (StepResult::hint_shift_px), and the track
// keeps the object's distance instead of reading the half mask as a farther object (with the
// move 0.9 and 3.4 cm off in the two frames, 2% and 6% far; without it 5.2 and 6.7 cm).
TEST_F(TrackerTest, ReplacesItsPredictionWhereTheObjectReappearsHalfHidden) {
  const auto pose_at = [](int t) {
    Sim3d p = PoseAt(0);
    p.translation += Vec3(t < 8 ? 0.008 * t : 0.064 - 0.04, 0, 0);
    return p;
  };
  const PinholeCamera camera = testing::TestCamera();
  TrackerOptions options;
  options.frame.top_k = 24;
  Tracker tracker(options, object_, bank_, extractor_);
  for (int t = 0; t < 10; ++t) {
    FrameInput frame = testing::RenderTestFrame(mesh_, pose_at(t), camera, t, DepthKind::kNone);
    if (t >= 5 && t < 8) {
      frame.mask.setTo(0);
      frame.bgr.setTo(cv::Scalar(40, 160, 40));
    } else if (t >= 8) {
      HideRightHalf(frame);
    }
    const StepResult s = tracker.Step(frame);
    ASSERT_TRUE(s.cam_from_obj.AllFinite()) << "frame " << t;
    if (t < 8) continue;
    const Sim3d truth = pose_at(t) * object_.obj_from_mesh.Inverse();
    if (t == 8) {
      EXPECT_TRUE(s.occlusion_hint);
      // Coasting predicts about 3 cm right of the last seen pose and the object is 0.8 cm left
      // of it: the visible left half lies partly outside the predicted silhouette, which moves
      // left (by the least shift that holds it, on a 4 px grid).
      EXPECT_LT(s.hint_shift_px.x, -8);
      EXPECT_GT(s.hint_shift_px.x, -60);
      EXPECT_EQ(s.hint_shift_px.y, 0);
    }
    // The frame where it reappears is held closely; the next one may drift a little farther.
    EXPECT_NEAR(s.cam_from_obj.translation.z() / truth.translation.z(), 1.0, t == 8 ? 0.05 : 0.08)
        << "frame " << t;
    EXPECT_LT(TranslationDistance(s.cam_from_obj, truth), t == 8 ? 0.02 : 0.04) << "frame " << t;
  }
}

// A frame that cannot be read (here: NaN in K, which Step() rejects) is skipped: the posterior
// is transported, the frames around it are tracked as well as without it, and nothing resets.
TEST_P(TrackerTest, SkippedFramesCostOnlyThemselves) {
  TrackerOptions options;
  options.frame.top_k = 24;
  Tracker tracker(options, object_, bank_, extractor_);
  const PinholeCamera camera = testing::TestCamera();
  const std::set<int> bad = {4, 7, 8};
  std::vector<StepResult> steps;
  for (int t = 0; t < 12; ++t) {
    FrameInput frame = testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, GetParam());
    if (bad.count(t) > 0) {
      frame.camera.fx = std::nan("");
      ASSERT_THROW(tracker.Step(frame), InputError);
      steps.push_back(tracker.SkipFrame(t));
      EXPECT_TRUE(steps.back().skipped);
      EXPECT_FALSE(steps.back().visible);
      EXPECT_LE(steps.back().confidence, 0.05);
    } else {
      steps.push_back(tracker.Step(frame));
    }
    const StepResult& s = steps.back();
    ASSERT_TRUE(s.cam_from_obj.AllFinite()) << "frame " << t;
    ASSERT_TRUE(std::isfinite(s.confidence)) << "frame " << t;
    EXPECT_FALSE(s.reset) << "frame " << t;
  }
  const Sim3d obj_from_mesh = object_.obj_from_mesh;
  const bool rgb_only = GetParam() == DepthKind::kNone;
  for (int t = 1; t < 12; ++t) {
    if (bad.count(t) > 0) continue;
    const Sim3d truth = PoseAt(t) * obj_from_mesh.Inverse();
    EXPECT_LT(RotationDistance(steps[t].cam_from_obj, truth) * 180 / M_PI, rgb_only ? 16.0 : 12.0)
        << "frame " << t;
    EXPECT_LT(TranslationDistance(steps[t].cam_from_obj, truth), rgb_only ? 0.04 : 0.015)
        << "frame " << t;
  }
  const SequenceResult seq = tracker.Finish();
  ASSERT_EQ(seq.smoothed.size(), steps.size());
  for (size_t t = 0; t < seq.smoothed.size(); ++t) {
    EXPECT_TRUE(seq.smoothed[t].AllFinite());
    EXPECT_TRUE(seq.viterbi[t].AllFinite());
  }
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  const int inter = cv::countNonZero((a > 0) & (b > 0)), uni = cv::countNonZero((a > 0) | (b > 0));
  return uni == 0 ? 1.0 : static_cast<double>(inter) / uni;
}

// Only frame 0 has a mask: the others get predicted masks, which match a static object.
TEST_P(TrackerTest, PredictsTheMaskOfAStaticObjectFromTheFirstMask) {
  TrackerOptions options;
  options.frame.top_k = 24;
  Tracker tracker(options, object_, bank_, extractor_);
  const PinholeCamera camera = testing::TestCamera();
  for (int t = 0; t < 6; ++t) {
    FrameInput frame = testing::RenderTestFrame(mesh_, PoseAt(2), camera, t, GetParam());
    const cv::Mat truth = frame.mask.clone();
    if (t > 0) frame.mask.release();
    const StepResult s = tracker.Step(frame);
    EXPECT_EQ(s.mask_source, t == 0 ? MaskSource::kGiven : MaskSource::kPredicted) << t;
    EXPECT_TRUE(s.mask_reliable) << "frame " << t;
    EXPECT_GE(MaskIoU(s.mask, truth), 0.9) << "frame " << t;
    EXPECT_TRUE(s.visible) << "frame " << t;
  }
}

// Only frame 0 has a mask; the object is hidden on frames 6..9 and moves on: the predicted
// masks say "not visible" while it is hidden and the track recovers after it reappears.
TEST_P(TrackerTest, RecoversFromFullOcclusionWithoutGivenMasks) {
  TrackerOptions options;
  options.frame.top_k = 24;
  Tracker tracker(options, object_, bank_, extractor_);
  const PinholeCamera camera = testing::TestCamera();
  const int occluded_from = 6, occluded_to = 10;
  std::vector<StepResult> steps;
  std::vector<cv::Mat> truth;
  for (int t = 0; t < 15; ++t) {
    FrameInput frame = testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, GetParam());
    if (t >= occluded_from && t < occluded_to) {
      frame.mask.setTo(0);
      frame.bgr.setTo(cv::Scalar(40, 160, 40));
      if (!frame.depth.empty()) frame.depth.setTo(0.25f);
    }
    truth.push_back(frame.mask.clone());
    if (t > 0) frame.mask.release();
    steps.push_back(tracker.Step(frame));
    ASSERT_TRUE(steps.back().cam_from_obj.AllFinite()) << "frame " << t;
  }
  for (int t = occluded_from; t < occluded_to; ++t) {
    EXPECT_FALSE(steps[t].visible) << "frame " << t;
    EXPECT_FALSE(steps[t].mask_reliable) << "frame " << t;
  }
  const Sim3d obj_from_mesh = object_.obj_from_mesh;
  const bool rgb_only = GetParam() == DepthKind::kNone;
  // Back within 3 frames of reappearance (one more than with given masks: the first masks
  // after the occlusion come from a stale pose, or from the whole-image colour search).
  for (int t = occluded_to + 3; t < 15; ++t) {
    const Sim3d truth_pose = PoseAt(t) * obj_from_mesh.Inverse();
    EXPECT_LT(RotationDistance(steps[t].cam_from_obj, truth_pose) * 180 / M_PI,
              rgb_only ? 16.0 : 12.0)
        << "frame " << t;
    EXPECT_LT(TranslationDistance(steps[t].cam_from_obj, truth_pose), rgb_only ? 0.05 : 0.015)
        << "frame " << t;
    EXPECT_GE(MaskIoU(steps[t].mask, truth[t]), 0.7) << "frame " << t;
  }
}

// First mask only; the object is hidden on frames 6..9 and reappears 12 cm to the side, where
// only the search finds it: the frames whose masks come from the search enter the refinements
// as trusted masks exactly when trust_searched_masks says so.
TEST_P(TrackerTest, TrustsSearchedMasksOnlyWhenToldTo) {
  const PinholeCamera camera = testing::TestCamera();
  for (const bool trust : {true, false}) {
    TrackerOptions options;
    options.frame.top_k = 24;
    options.trust_searched_masks = trust;
    Tracker tracker(options, object_, bank_, extractor_);
    int searched = 0;
    for (int t = 0; t < 14; ++t) {
      Sim3d pose = PoseAt(t);
      if (t >= 10) pose.translation.x() += 0.12;
      FrameInput frame = testing::RenderTestFrame(mesh_, pose, camera, t, GetParam());
      if (t >= 6 && t < 10) {
        frame.bgr.setTo(cv::Scalar(40, 160, 40));
        if (!frame.depth.empty()) frame.depth.setTo(0.25f);
      }
      if (t > 0) frame.mask.release();
      const StepResult step = tracker.Step(frame);
      if (step.mask_source != MaskSource::kSearched || !step.visible) continue;
      ++searched;
      EXPECT_EQ(step.refine_mask_usable, trust) << "frame " << t;
    }
    EXPECT_GT(searched, 0) << "trust " << trust;
  }
}

TEST(ColourModel, SeparatesObjectColoursFromTheLocalBackground) {
  cv::Mat bgr(60, 80, CV_8UC3, cv::Scalar(200, 200, 200));
  cv::Mat mask = cv::Mat::zeros(bgr.size(), CV_8U);
  cv::rectangle(bgr, cv::Rect(20, 15, 30, 25), cv::Scalar(20, 40, 220), cv::FILLED);
  cv::rectangle(mask, cv::Rect(20, 15, 30, 25), cv::Scalar(255), cv::FILLED);
  ColourModel model;
  EXPECT_TRUE(model.Empty());
  model.Learn(bgr, mask, 10, 1.0);
  ASSERT_FALSE(model.Empty());
  const cv::Mat p = model.ForegroundProbability(bgr, cv::Rect(0, 0, bgr.cols, bgr.rows));
  EXPECT_GT(p.at<float>(25, 30), 0.95f);
  EXPECT_LT(p.at<float>(2, 2), 0.05f);
  cv::Mat unseen(1, 1, CV_8UC3, cv::Scalar(0, 255, 0));
  EXPECT_FLOAT_EQ(model.ForegroundProbability(unseen, cv::Rect(0, 0, 1, 1)).at<float>(0, 0), 0.5f);
}

TEST(MaskPredictor, WithoutPoseOrColourModelPredictsNothing) {
  MaskPredictor predictor;
  FrameInput frame;
  frame.bgr = cv::Mat(40, 40, CV_8UC3, cv::Scalar(1, 2, 3));
  const MaskPrediction p = predictor.Predict(frame, {}, 0.1);
  EXPECT_EQ(p.source, MaskSource::kNone);
  EXPECT_FALSE(p.reliable);
  EXPECT_EQ(cv::countNonZero(p.mask), 0);
  MaskPredictorOptions bad;
  bad.band_px = 0;
  EXPECT_FALSE(bad.Validate().empty());
}

// Red discs (object colour) on a grey wall 1 m away, with measured depth, for MaskPredictor.
constexpr int kDiscRadius = 20;
const cv::Scalar kRed(20, 40, 220), kGrey(190, 190, 190);

FrameInput DiscFrame(const std::vector<std::pair<cv::Point, float>>& discs) {
  FrameInput f;
  f.camera = testing::TestCamera(160, 120);
  f.bgr = cv::Mat(120, 160, CV_8UC3, kGrey);
  f.depth = cv::Mat(120, 160, CV_32F, cv::Scalar(1.0f));
  f.depth_kind = DepthKind::kMeasured;
  for (const auto& [centre, z] : discs) {
    cv::circle(f.bgr, centre, kDiscRadius, kRed, cv::FILLED);
    cv::circle(f.depth, centre, kDiscRadius, cv::Scalar(z), cv::FILLED);
  }
  return f;
}

cv::Mat DiscMask(cv::Point centre) {
  cv::Mat m = cv::Mat::zeros(120, 160, CV_8U);
  cv::circle(m, centre, kDiscRadius, cv::Scalar(255), cv::FILLED);
  return m;
}

cv::Mat RenderedDisc(cv::Point centre, float z) {
  cv::Mat d = cv::Mat::zeros(120, 160, CV_32F);
  cv::circle(d, centre, kDiscRadius, cv::Scalar(z), cv::FILLED);
  return d;
}

// The pose's silhouette is 20 px off the object; the previous mask moved by the motion (the
// shape prior) is 2 px off: the mask follows the image, not the pose (without the near search,
// which would find the object's colour by itself).
TEST(MaskPredictor, AShapePriorKeepsTheMaskOnTheObjectWhenThePoseIsOff) {
  MaskPredictorOptions options;
  options.near_search_radius = 0;
  MaskPredictor predictor(options);
  predictor.Observe(DiscFrame({{{80, 60}, 0.5f}}), DiscMask({80, 60}), true);
  const FrameInput frame = DiscFrame({{{90, 60}, 0.5f}});
  const cv::Mat truth = DiscMask({90, 60}), rendered = RenderedDisc({70, 60}, 0.5f);
  const MaskPrediction with_prior = predictor.Predict(frame, rendered, 0.1, 0, DiscMask({88, 60}));
  const MaskPrediction pose_only = predictor.Predict(frame, rendered, 0.1, 0);
  EXPECT_EQ(with_prior.source, MaskSource::kPredicted);
  EXPECT_GE(MaskIoU(with_prior.mask, truth), 0.9);
  EXPECT_LT(MaskIoU(pose_only.mask, truth), 0.8);
}

// The previous mask took in an object-coloured look-alike far from the object (a stray blob):
// beyond prior_reach_rel silhouette sizes of the predicted silhouette it no longer guides the
// mask, which keeps to the object; with the whole prior (0) the look-alike stays in the mask.
TEST(MaskPredictor, AStrayBlobOfThePreviousMaskIsNotCarriedOn) {
  const cv::Point object(80, 60), look_alike(18, 100);
  for (const bool with_depth : {true, false}) {
    FrameInput frame = DiscFrame({{object, 0.5f}, {look_alike, 0.5f}});
    FrameInput first = DiscFrame({{object, 0.5f}});
    if (!with_depth) {
      frame.depth = first.depth = cv::Mat();
      frame.depth_kind = first.depth_kind = DepthKind::kNone;
    }
    const cv::Mat prior = DiscMask(object) | DiscMask(look_alike);
    MaskPredictorOptions options;
    MaskPredictor near(options);
    options.prior_reach_rel = 0;
    MaskPredictor whole(options);
    for (MaskPredictor* p : {&near, &whole}) p->Observe(first, DiscMask(object), true);
    const cv::Mat rendered = RenderedDisc(object, 0.5f);
    const MaskPrediction kept_near = near.Predict(frame, rendered, 0.1, 0, prior);
    const MaskPrediction kept_whole = whole.Predict(frame, rendered, 0.1, 0, prior);
    EXPECT_GE(MaskIoU(kept_near.mask, DiscMask(object)), 0.9) << "depth " << with_depth;
    EXPECT_LT(MaskIoU(kept_whole.mask, DiscMask(object)), 0.7) << "depth " << with_depth;
  }
  MaskPredictorOptions bad;
  bad.prior_reach_rel = -1;
  EXPECT_FALSE(bad.Validate().empty());
}

// The object moved 35 px (its radius is 20) and the pose did not follow: the silhouette of the
// pose is unsupported, and an object-coloured blob near the last mask is taken instead. A
// look-alike as far from the last mask as the object's size is not (that takes the whole-image
// search, after search_after_frames).
TEST(MaskPredictor, ANearSearchFindsTheObjectBesideAStalePose) {
  const cv::Point seen(80, 60), moved(115, 60), look_alike(25, 95);
  const cv::Mat rendered = RenderedDisc(seen, 0.5f);
  for (const double radius : {1.0, 0.0}) {
    MaskPredictorOptions options;
    options.near_search_radius = radius;
    MaskPredictor predictor(options);
    predictor.Observe(DiscFrame({{seen, 0.5f}}), DiscMask(seen), true);
    const MaskPrediction p =
        predictor.Predict(DiscFrame({{moved, 0.5f}, {look_alike, 0.5f}}), rendered, 0.1, 0);
    if (radius > 0) {
      EXPECT_EQ(p.source, MaskSource::kSearched);
      EXPECT_GE(MaskIoU(p.mask, DiscMask(moved)), 0.9);
    } else {
      EXPECT_EQ(p.source, MaskSource::kPredicted);
      EXPECT_LT(MaskIoU(p.mask, DiscMask(moved)), 0.5);
    }
    const MaskPrediction hidden =
        predictor.Predict(DiscFrame({{look_alike, 0.5f}}), rendered, 0.1, 0);
    EXPECT_NE(hidden.source, MaskSource::kSearched);
    EXPECT_FALSE(hidden.reliable);
  }
  MaskPredictorOptions bad;
  bad.near_search_radius = -1;
  EXPECT_FALSE(bad.Validate().empty());
}

// 70% of the object is behind a wall-coloured occluder in front of it: the rest still supports
// the (correct) pose, and the mask is the visible part.
TEST(MaskPredictor, AnOccluderDoesNotCountAgainstThePose) {
  MaskPredictor predictor;
  predictor.Observe(DiscFrame({{{80, 60}, 0.5f}}), DiscMask({80, 60}), true);
  FrameInput frame = DiscFrame({{{80, 60}, 0.5f}});
  const cv::Rect occluder(50, 30, 38, 60);
  frame.bgr(occluder).setTo(kGrey);
  frame.depth(occluder).setTo(0.3f);
  cv::Mat visible = DiscMask({80, 60});
  visible(occluder).setTo(0);
  const MaskPrediction p = predictor.Predict(frame, RenderedDisc({80, 60}, 0.5f), 0.1);
  EXPECT_TRUE(p.reliable) << p.support;
  EXPECT_GE(MaskIoU(p.mask, visible), 0.85);
  // Wholly hidden: nothing supports the pose.
  frame.depth(cv::Rect(50, 30, 60, 60)).setTo(0.3f);
  frame.bgr(cv::Rect(50, 30, 60, 60)).setTo(kGrey);
  EXPECT_FALSE(predictor.Predict(frame, RenderedDisc({80, 60}, 0.5f), 0.1).reliable);
}

// The pose is a radius off the object: about a third of its silhouette agrees with the
// measured depth. That is reliable against measured depth (min_support_measured_depth 0.25) and
// not with the colour-only threshold (0.35) in its place.
TEST(MaskPredictor, MeasuredDepthSupportHasItsOwnThreshold) {
  for (const double threshold : {0.25, 0.35}) {
    MaskPredictorOptions options;
    options.near_search_radius = 0;
    options.min_support_measured_depth = threshold;
    MaskPredictor predictor(options);
    predictor.Observe(DiscFrame({{{80, 60}, 0.5f}}), DiscMask({80, 60}), true);
    const MaskPrediction p =
        predictor.Predict(DiscFrame({{{80, 60}, 0.5f}}), RenderedDisc({100, 60}, 0.5f), 0.1);
    EXPECT_GT(p.support, 0.25) << threshold;
    EXPECT_LT(p.support, 0.35) << threshold;
    EXPECT_EQ(p.reliable, threshold < 0.3) << p.support;
  }
  MaskPredictorOptions bad;
  bad.min_support_measured_depth = 1.5;
  EXPECT_FALSE(bad.Validate().empty());
}

// RGB only: the lower half of the object turns a dark red that the colour model learned as
// background (a dark-red bar beside the first mask). Where the observed colour matches the
// mesh's rendered colour, that half stays in the mask; without the comparison it is cut.
TEST(MaskPredictor, TheRenderedColourKeepsAFaceTheColourModelCallsBackground) {
  const cv::Scalar kDarkRed(10, 20, 110);
  const cv::Point centre(80, 60);
  const cv::Rect lower(centre.x - kDiscRadius, centre.y + 2, 2 * kDiscRadius + 1, kDiscRadius);
  for (const double match : {0.05, 0.0}) {
    MaskPredictorOptions options;
    options.near_search_radius = 0;
    options.rendered_colour_match = match;
    MaskPredictor predictor(options);
    FrameInput first = DiscFrame({{centre, 0.5f}});
    first.depth.release();
    first.depth_kind = DepthKind::kNone;
    first.bgr(cv::Rect(centre.x + kDiscRadius + 4, 30, 10, 60)).setTo(kDarkRed);
    predictor.Observe(first, DiscMask(centre), true);
    FrameInput frame = first;
    frame.bgr = first.bgr.clone();
    frame.bgr(cv::Rect(centre.x + kDiscRadius + 4, 30, 10, 60)).setTo(kGrey);
    cv::Mat lower_half = DiscMask(centre) & [&] {
      cv::Mat m = cv::Mat::zeros(120, 160, CV_8U);
      m(lower).setTo(255);
      return m;
    }();
    frame.bgr.setTo(kDarkRed, lower_half);
    cv::Mat rendered_bgr = cv::Mat(120, 160, CV_8UC3, cv::Scalar(0, 0, 0));
    rendered_bgr.setTo(kRed, DiscMask(centre));
    // The renderer shades the face darker than the camera sees it: the chromaticity matches.
    rendered_bgr.setTo(cv::Scalar(14, 28, 150), lower_half);
    const MaskPrediction p =
        predictor.Predict(frame, RenderedDisc(centre, 0.5f), 0.1, 0, {}, rendered_bgr);
    if (match > 0) {
      EXPECT_GE(MaskIoU(p.mask, DiscMask(centre)), 0.9) << match;
    } else {
      EXPECT_LT(MaskIoU(p.mask, DiscMask(centre)), 0.8) << match;
    }
    // Colour is not compared where measured depth decides.
    FrameInput measured = DiscFrame({{centre, 0.5f}});
    measured.bgr = frame.bgr.clone();
    const MaskPrediction with_depth =
        predictor.Predict(measured, RenderedDisc(centre, 0.5f), 0.1, 0, {}, rendered_bgr);
    const MaskPrediction with_depth_only =
        predictor.Predict(measured, RenderedDisc(centre, 0.5f), 0.1, 0, {});
    EXPECT_EQ(cv::countNonZero(with_depth.mask != with_depth_only.mask), 0) << match;
  }
  MaskPredictorOptions bad;
  bad.rendered_colour_match = -0.1;
  EXPECT_FALSE(bad.Validate().empty());
}

// Lost object, whole-image search: an object-coloured blob of the right size in pixels but at
// almost twice the distance (3.6 times the area in square metres) is a look-alike; at the
// object's distance it is taken.
TEST(MaskPredictor, TheSearchRejectsALookAlikeOfTheWrongSizeInMetres) {
  MaskPredictor predictor;
  predictor.Observe(DiscFrame({{{80, 60}, 0.5f}}), DiscMask({80, 60}), true);
  const MaskPrediction far = predictor.Predict(DiscFrame({{{40, 60}, 0.95f}}), {}, 0.1);
  EXPECT_NE(far.source, MaskSource::kSearched);
  EXPECT_EQ(cv::countNonZero(far.mask), 0);
  const MaskPrediction near = predictor.Predict(DiscFrame({{{40, 60}, 0.5f}}), {}, 0.1);
  EXPECT_EQ(near.source, MaskSource::kSearched);
  EXPECT_GE(MaskIoU(near.mask, DiscMask({40, 60})), 0.8);
}

// Lost object, whole-image search: a look-alike twice as far whose size fits in pixels and in
// square metres (radius 14 px at 1 m against 20 px at 0.5 m: 0.49 and 1.96 times the given
// mask's areas) is not taken, since the object does not jump in depth while it is lost; with
// the depth ratio unbounded it is.
TEST(MaskPredictor, TheSearchRejectsALookAlikeFarBehindWhereTheObjectWasSeen) {
  FrameInput far_frame = DiscFrame({});
  far_frame.depth.setTo(2.0f);  // the wall behind, so that the blob's depth is its own
  cv::circle(far_frame.bgr, {40, 60}, 14, kRed, cv::FILLED);
  cv::circle(far_frame.depth, {40, 60}, 14, cv::Scalar(1.0f), cv::FILLED);
  for (const bool bounded : {true, false}) {
    MaskPredictorOptions options;
    if (!bounded) options.search_max_depth_ratio = 100;
    MaskPredictor predictor(options);
    predictor.Observe(DiscFrame({{{80, 60}, 0.5f}}), DiscMask({80, 60}), true);
    const MaskPrediction p = predictor.Predict(far_frame, {}, 0.1);
    EXPECT_EQ(p.source == MaskSource::kSearched, !bounded);
    EXPECT_EQ(cv::countNonZero(p.mask) > 0, !bounded);
  }
  MaskPredictorOptions bad;
  bad.search_max_depth_ratio = 0.5;
  EXPECT_FALSE(bad.Validate().empty());
}

// Refinement of the causal output (issue 14): on the moving box it tracks at least as well as
// without it (mean errors within 10% plus 0.3 deg / 1 mm), stays finite and reports itself.
TEST_P(TrackerTest, RefinementTracksAtLeastAsWellAsWithout) {
  const PinholeCamera camera = testing::TestCamera();
  auto run = [&](int iterations, std::vector<StepResult>* steps) {
    TrackerOptions options;
    options.frame.top_k = 24;
    options.refine.refine.iterations = iterations;
    Tracker tracker(options, object_, bank_, extractor_);
    for (int t = 0; t < 10; ++t) {
      steps->push_back(
          tracker.Step(testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, GetParam())));
    }
    const SequenceResult seq = tracker.Finish();
    for (size_t t = 0; t < seq.smoothed.size(); ++t) {
      EXPECT_TRUE(seq.smoothed[t].AllFinite());
      EXPECT_TRUE(seq.viterbi[t].AllFinite());
    }
  };
  std::vector<StepResult> off, on;
  run(0, &off);
  run(TrackRefineOptions{}.refine.iterations, &on);
  const Sim3d obj_from_mesh = object_.obj_from_mesh;
  double rot_off = 0, rot_on = 0, trans_off = 0, trans_on = 0;
  for (int t = 0; t < 10; ++t) {
    const Sim3d truth = PoseAt(t) * obj_from_mesh.Inverse();
    ASSERT_TRUE(on[t].cam_from_obj.AllFinite()) << "frame " << t;
    ASSERT_TRUE(std::isfinite(on[t].confidence));
    EXPECT_FALSE(off[t].refine.ran);
    EXPECT_TRUE(on[t].refine.ran) << "frame " << t;
    EXPECT_TRUE(std::isfinite(on[t].refine.loss_before) && std::isfinite(on[t].refine.loss_after));
    if (on[t].refine.accepted) {
      EXPECT_LE(on[t].refine.loss_after, on[t].refine.loss_before);
    }
    EXPECT_GE(on[t].refine.fusion_weight, 0.0);
    EXPECT_LE(on[t].refine.fusion_weight, 1.0);
    rot_off += RotationDistance(off[t].cam_from_obj, truth) * 180 / M_PI / 10;
    rot_on += RotationDistance(on[t].cam_from_obj, truth) * 180 / M_PI / 10;
    trans_off += TranslationDistance(off[t].cam_from_obj, truth) / 10;
    trans_on += TranslationDistance(on[t].cam_from_obj, truth) / 10;
  }
  EXPECT_LE(rot_on, 1.1 * rot_off + 0.3) << "mean rotation error, deg";
  EXPECT_LE(trans_on, 1.1 * trans_off + 0.001) << "mean translation error, m";
}

// refine.iterations = 0 turns every stage off: the poses are those of the unrefined tracker bit
// for bit, whatever the other refinement options say.
TEST_P(TrackerTest, ZeroRefineIterationsReproduceTheUnrefinedTracker) {
  const PinholeCamera camera = testing::TestCamera();
  auto run = [&](const TrackRefineOptions& refine) {
    TrackerOptions options;
    options.frame.top_k = 24;
    options.refine = refine;
    Tracker tracker(options, object_, bank_, extractor_);
    std::vector<Sim3d> poses;
    for (int t = 0; t < 5; ++t) {
      const StepResult s =
          tracker.Step(testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, GetParam()));
      EXPECT_FALSE(s.refine.ran);
      EXPECT_EQ(s.ms_refine, 0.0);
      poses.push_back(s.cam_from_obj);
    }
    const SequenceResult seq = tracker.Finish();
    poses.insert(poses.end(), seq.smoothed.begin(), seq.smoothed.end());
    return poses;
  };
  TrackRefineOptions plain;
  plain.map = false;  // no stage at all: the code path of the tracker before refinement
  plain.refine.iterations = 0;
  TrackRefineOptions zero;
  zero.refine.iterations = 0;
  zero.candidates = 8;
  zero.propagated = 8;
  zero.output = RefineOutput::kFused;
  const std::vector<Sim3d> a = run(plain), b = run(zero);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].rotation, b[i].rotation) << i;
    EXPECT_EQ(a[i].translation, b[i].translation) << i;
    EXPECT_EQ(a[i].scale, b[i].scale) << i;
  }
}

// Every parallel stage of Step() (refinement of H_prop and of the leading rows, the frame
// estimate, the memory update) writes only its own slots: the poses, confidences and bank do
// not depend on the number of threads, nor on SetNumThreads between frames (the track runner
// hands a track the threads of finished tracks). Frame 3 has no mask (a predicted one).
TEST_P(TrackerTest, ResultsDoNotDependOnTheThreadCount) {
  const PinholeCamera camera = testing::TestCamera();
  auto run = [&](int threads, bool switch_threads = false) {
    TrackerOptions options;
    options.frame.top_k = 16;
    options.frame.num_threads = threads;
    options.refine.refine.iterations = 4;
    options.refine.candidates = 3;
    options.refine.propagated = 3;
    Tracker tracker(options, object_, bank_, extractor_);
    std::vector<std::pair<Sim3d, double>> out;
    for (int t = 0; t < 5; ++t) {
      FrameInput frame = testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, GetParam());
      if (t == 3) frame.mask.release();
      if (switch_threads) tracker.SetNumThreads(t % 2 == 0 ? 1 : 2);
      const StepResult s = tracker.Step(frame);
      out.emplace_back(s.cam_from_obj, s.confidence);
    }
    if (switch_threads) tracker.SetNumThreads(3);
    const SequenceResult seq = tracker.Finish();
    for (size_t t = 0; t < seq.smoothed.size(); ++t) {
      out.emplace_back(seq.smoothed[t], seq.smoothed_confidence[t]);
      out.emplace_back(seq.viterbi[t], seq.viterbi_confidence[t]);
    }
    return out;
  };
  const auto one = run(1), three = run(3), switched = run(1, true);
  ASSERT_EQ(one.size(), three.size());
  ASSERT_EQ(one.size(), switched.size());
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].first.ToMatrix(), three[i].first.ToMatrix()) << i;  // bit-identical
    EXPECT_EQ(one[i].second, three[i].second) << i;
    EXPECT_EQ(one[i].first.ToMatrix(), switched[i].first.ToMatrix()) << i;
    EXPECT_EQ(one[i].second, switched[i].second) << i;
  }
}

// A cost that follows difficulty (issue 13): on an easy sequence most frames run the reduced
// pool (H_prop alone, no retrieval), the full pool still comes every full_pool_every frames and
// after the object was hidden, and the poses stay as good as the full pool's.
TEST_P(TrackerTest, ReducedPoolFollowsAnEasyTrackAndFallsBackToTheFullPool) {
  const PinholeCamera camera = testing::TestCamera();
  const int hidden = 9;  // frame 9: object hidden
  auto run = [&](int full_pool_every) {
    TrackerOptions options;
    options.frame.top_k = 24;
    options.pool.full_pool_every = full_pool_every;
    options.pool.min_confidence = 0.2;
    options.pool.min_mode_mass = 0.5;
    Tracker tracker(options, object_, bank_, extractor_);
    std::vector<StepResult> steps;
    for (int t = 0; t < 14; ++t) {
      FrameInput frame = testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, GetParam());
      if (t == hidden) {
        frame.mask.setTo(0);
        frame.bgr.setTo(cv::Scalar(40, 160, 40));
        if (!frame.depth.empty()) frame.depth.setTo(0.25f);
      }
      steps.push_back(tracker.Step(frame));
    }
    return steps;
  };
  const std::vector<StepResult> full = run(1), scheduled = run(4);
  int reduced = 0;
  int since_full = 0;
  for (size_t t = 0; t < scheduled.size(); ++t) {
    const StepResult& s = scheduled[t];
    EXPECT_EQ(full[t].pool, PoolKind::kFull);
    EXPECT_EQ(s.diagnostics.reduced_pool, s.pool == PoolKind::kReduced) << t;
    if (s.pool == PoolKind::kReduced) {
      ++reduced;
      ++since_full;
      EXPECT_EQ(s.diagnostics.num_retrieval, 0) << t;
      EXPECT_LT(since_full, 4) << "the full pool must come every 4 frames, frame " << t;
    } else {
      since_full = 0;
    }
  }
  EXPECT_EQ(scheduled[0].pool, PoolKind::kFull);
  EXPECT_EQ(scheduled[hidden + 1].pool, PoolKind::kFull);  // after an invisible frame
  EXPECT_GE(reduced, 4);
  const Sim3d obj_from_mesh = object_.obj_from_mesh;
  const bool rgb_only = GetParam() == DepthKind::kNone;
  for (size_t t = 1; t < scheduled.size(); ++t) {
    if (static_cast<int>(t) == hidden) continue;
    const Sim3d truth = PoseAt(static_cast<int>(t)) * obj_from_mesh.Inverse();
    const double full_deg = RotationDistance(full[t].cam_from_obj, truth) * 180 / M_PI;
    const double deg = RotationDistance(scheduled[t].cam_from_obj, truth) * 180 / M_PI;
    EXPECT_LT(deg, std::max(rgb_only ? 16.0 : 12.0, full_deg + 2.0)) << "frame " << t;
    EXPECT_LT(TranslationDistance(scheduled[t].cam_from_obj, truth), rgb_only ? 0.04 : 0.015)
        << "frame " << t;
  }
}

// Proxy depth: no refinement unless with_proxy_depth (the lane default, by measurement).
TEST_F(TrackerTest, ProxyDepthFramesAreRefinedOnlyWhenAskedTo) {
  const PinholeCamera camera = testing::TestCamera();
  for (const bool with_proxy : {false, true}) {
    TrackerOptions options;
    options.frame.top_k = 24;
    options.frame.metric_scale = false;
    options.refine.with_proxy_depth = with_proxy;
    Tracker tracker(options, object_, bank_, extractor_);
    for (int t = 0; t < 3; ++t) {
      const StepResult s =
          tracker.Step(testing::RenderTestFrame(mesh_, PoseAt(t), camera, t, DepthKind::kProxy));
      EXPECT_EQ(s.refine.ran, with_proxy) << "frame " << t;
      EXPECT_TRUE(s.cam_from_obj.AllFinite());
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Lanes, TrackerTest,
                         ::testing::Values(DepthKind::kMeasured, DepthKind::kNone),
                         [](const auto& info) { return std::string(DepthKindName(info.param)); });

TEST(TrackerOptionsTest, RefineOptionsAreValidated) {
  TrackerOptions options;
  EXPECT_TRUE(options.Validate().empty());
  options.refine.candidates = -1;
  EXPECT_FALSE(options.Validate().empty());
  options = TrackerOptions{};
  options.refine.refine.iterations = -1;
  EXPECT_FALSE(options.Validate().empty());
  options = TrackerOptions{};
  options.refine.min_support_radius_rad = std::nan("");
  EXPECT_FALSE(options.Validate().empty());
  options = TrackerOptions{};
  options.refine.min_visible_ratio = 1.5;
  EXPECT_FALSE(options.Validate().empty());
}

TEST(TrackerInput, MalformedFrameIsInputError) {
  Rng rng(3);
  const Mesh mesh = testing::MakeTexturedBox(rng, Vec3(0.08, 0.12, 0.05), 8);
  const OnboardedObject object = testing::OnboardTestObject(mesh);
  BuiltinDescriptorExtractor extractor;
  const TemplateBank bank = TemplateBank::Build(object, extractor);
  Tracker tracker(TrackerOptions{}, object, bank, extractor);
  FrameInput frame =
      testing::RenderTestFrame(mesh, PoseAt(0), testing::TestCamera(), 0, DepthKind::kNone);
  frame.camera.fx = std::nan("");
  EXPECT_THROW(tracker.Step(frame), InputError);
}

}  // namespace
}  // namespace grcpose
