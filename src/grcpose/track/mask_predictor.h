#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "grcpose/track/observation.h"

namespace grcpose {

// Where the mask of a frame came from (StepResult::mask_source).
enum class MaskSource {
  kGiven,      // FrameInput::mask (a segmenter's output, or the dataset's)
  kPredicted,  // rendered from the propagated posterior and checked against colour and depth
  kSearched,   // whole-image search with the colour model (the prediction was unreliable)
  kNone,       // nothing to predict from (no pose yet and no colour model): treated as invisible
};
const char* MaskSourceName(MaskSource source);

struct MaskPredictorOptions {
  int band_px = 8;  // colour decides inside a band of this half-width
  double depth_tolerance_rel =
      0.1;                   // |measured - rendered depth| tolerance, fraction of d_o (>= 1 cm)
  int histogram_bins = 16;   // per BGR channel
  double update_rate = 0.1;  // colour-model EMA rate from reliable predicted masks
  // A prediction is reliable when at least this fraction of the rendered silhouette is
  // supported (colour, and depth where measured) and the kept mask is not tiny.
  double min_support = 0.35;
  // The same where the support was measured against measured depth (the rendered surface's
  // agreement with it, which a wrong pose rarely has). First mask only, metric CAD + depth,
  // causal AR on synth hard 11 / 12 / 13 and medium 7: 0.35 61.8 / 55.1 / 50.6 / 97.5, 0.25
  // 74.8 / 55.1 / 62.4 / 97.0 (RGB only, 0.25 for min_support lowered hard 11 from 23.7 to
  // 20.8).
  double min_support_measured_depth = 0.25;
  int min_pixels = 64;
  // Whole-image search: accepted blobs have this range of the reference (given) mask's area,
  // and it runs only after this many consecutive frames without a supported mask (a short
  // occlusion is carried by the posterior; a search that finds a look-alike costs more).
  double search_min_area_ratio = 0.2, search_max_area_ratio = 5.0;
  int search_after_frames = 3;
  // After a frame whose mask came from the search, an unsupported prediction is replaced by a
  // search at once: the object was found by its colour and the pose has not caught up with it
  // (hard 11 scene 0, first mask only: the mug's searched masks had IoU 0.85-0.97 with the
  // truth while the poses fitted to them rendered next to it, so every search was followed by
  // three frames without a mask).
  bool search_after_search = true;
  // Before that, an unsupported prediction is replaced by a search near where the object was
  // last seen: a blob whose centre is within this many silhouette sizes of the last mask's
  // centre (a fast move without a motion edge leaves the unmoved silhouette beside the object;
  // hard 11 scene 0 at frame 13: 20 px on a 60 px mug). 0: no near search.
  double near_search_radius = 1.0;
  // The moved previous mask is the shape prior only within this many silhouette sizes of the
  // rendered silhouette's bounding box; beyond it the prior is dropped. A stray object-coloured
  // blob that got into one mask stays in the next (inside the prior the colour needs less), and
  // the region the mask is decided in grows with it to the whole image (hard 13 RGB only, first
  // mask only: p90 of the mask time 77 ms). 0: the whole moved mask.
  double prior_reach_rel = 0.5;
  // With measured depth, a searched blob's area in square metres is within
  // [search_min_area_ratio, search_max_metric_ratio] of the given mask's (a look-alike at
  // another distance has a plausible pixel area but not a plausible size).
  double search_max_metric_ratio = 2.5;
  // With measured depth, a searched blob's median depth is within this ratio of the object's
  // depth in the last given or reliable mask: a look-alike on a wall 3.6x farther, of a
  // plausible size in pixels and in metres, held the track for 14 frames (hard 11 scene 4,
  // first mask only).
  double search_max_depth_ratio = 1.5;
  // Silhouette pixels behind an occluder are left out of the support while at least this
  // fraction of the silhouette is seen.
  double min_visible_fraction = 0.15;
  // Without measured depth, a pixel of the rendered surface (moved by the motion) whose
  // chromaticity (r, g) / (r + g + b) lies within this L1 distance of the rendered colour's
  // (nearest of its 3x3 rendered neighbours) is the object, whatever the colour model makes of
  // it: a face turning into view, or in shadow, has colours the first mask never showed and
  // the model takes them for background. Needs a mesh with colour; 0: off. Pixels darker than
  // colour_match_min_brightness (B + G + R) in either image have no usable chromaticity.
  // First mask only, RGB only, causal AR on synth hard 11 / 12 / 13 / 14 and medium 7, with
  // RelativeMotionOptions::unmasked_region_without_depth: 0.04 31.5 / 28.8 / 38.4 / 28.4 / 76.4
  // (mean 40.7), 0.05 27.0 / 30.6 / 37.6 / 29.5 / 76.0 (40.1), 0.06 27.6 / 31.5 / 38.8 / 36.3 /
  // 75.9 (42.0); neither, 23.7 / 24.2 / 33.2 / 27.0 / 72.4 (36.1).
  double rendered_colour_match = 0.06;
  int colour_match_min_brightness = 60;
  std::string Validate() const;
};

// Foreground/background colour histograms, as region-based trackers keep them: learned from a
// given mask (foreground) and a band around it (local background).
class ColourModel {
 public:
  explicit ColourModel(int bins = 16) : bins_(bins) {}
  // rate 1 replaces the model; smaller rates blend it in (EMA).
  void Learn(const cv::Mat& bgr, const cv::Mat& mask, int background_band_px, double rate);
  bool Empty() const { return fg_.empty(); }
  // P(foreground | colour) per pixel of `roi` (CV_32F, 0.5 where the model knows nothing).
  cv::Mat ForegroundProbability(const cv::Mat& bgr, const cv::Rect& roi) const;

 private:
  int Bin(const cv::Vec3b& c) const;
  int bins_;
  std::vector<float> fg_, bg_;  // normalised histograms
};

struct MaskPrediction {
  cv::Mat mask;  // CV_8U 0/255 of the image size
  MaskSource source = MaskSource::kNone;
  bool reliable = false;
  double support = 0;  // fraction of the rendered silhouette that colour (and depth) support
};

// Predicts the mask of a frame that has none (issue "first-frame masks"): the silhouette of the
// propagated MAP pose, rendered, is cut where measured depth shows an occluder in front or
// background behind, and its boundary band is decided by the colour model. When that is not
// supported by the image (occlusion, loss), a whole-image colour search looks for the object.
class MaskPredictor {
 public:
  explicit MaskPredictor(const MaskPredictorOptions& options = {});
  // A frame's mask was given or predicted reliably: learn from it.
  // `frame`: its colour, and its measured depth for the object's size in metres.
  void Observe(const FrameInput& frame, const cv::Mat& mask, bool given);
  // `rendered_depth`: CV_32F depth of the predicted pose (empty: no pose to predict from);
  // `frame.depth` is used when the frame has measured or proxy depth. `unsupported_frames`:
  // how many frames in a row had no supported mask; from one on the predicted pose is stale,
  // so colour and depth may extend the mask up to a third of the silhouette's size beyond it;
  // from search_after_frames on (or without a pose) an unsupported prediction is replaced by
  // a whole-image search.
  // `rendered_bgr`: the rendered colour of the predicted pose (empty: not compared; see
  // rendered_colour_match).
  // `prior`: a shape prior that follows the image (the previous frame's mask moved by the
  // motion; empty: the rendered silhouette is the shape). With it the mask is decided around
  // the prior, and measured depth is checked against the depth range inside the prior as well
  // as against the rendering, so that an error of the pose does not become an error of the mask.
  MaskPrediction Predict(const FrameInput& frame, const cv::Mat& rendered_depth, double diameter_m,
                         int unsupported_frames = 0, const cv::Mat& prior = {},
                         const cv::Mat& rendered_bgr = {}) const;
  bool HasColourModel() const { return !colour_.Empty(); }

 private:
  MaskPrediction FromRendering(const FrameInput& frame, const cv::Mat& rendered_depth,
                               double diameter_m, bool widen, const cv::Mat& prior,
                               const cv::Mat& rendered_bgr) const;
  cv::Mat PriorNearSilhouette(const cv::Mat& prior, const cv::Mat& silhouette) const;
  // `max_distance_px` > 0: only blobs whose centre is that close to the last mask's.
  MaskPrediction Search(const FrameInput& frame, double max_distance_px = 0) const;

  MaskPredictorOptions options_;
  ColourModel colour_;
  double reference_area_ = 0;         // pixels of the last given mask
  double reference_metric_area_ = 0;  // its area in m^2 (measured depth), 0 when unknown
  double last_depth_m_ = 0;  // median measured depth in the last observed mask, 0 when unknown
  std::optional<cv::Point2d> last_centroid_;  // of the last given or reliable mask
};

}  // namespace grcpose
