#include "engine/pipeline/clean_job.h"

#include <chrono>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/inpaint/spatial_inpaint.h"
#include "engine/inpaint/timeline_frames.h"
#include "engine/inpaint/timeline_inpaint.h"

namespace fl::pipeline {

void CleanJobOptions::Check() const {
  mosaic.Check();
  inpaint::parseAppearance(appearance);
  require(patch >= 5 && patch % 2 == 1 && patch <= 61, "patch", "must be odd in [5, 61]");
  require(stage2_patch >= 3 && stage2_patch % 2 == 1 && stage2_patch <= 101, "stage2_patch",
          "must be odd in [3, 101]");
  require(tau_motion > 0.0 && tau_motion < 1.0, "tau_motion", "must be in (0, 1)");
  require(T_motion > 0.0 && T_motion <= 1.0, "T_motion", "must be in (0, 1]");
  require(tau_app >= 0.0 && tau_app < 1.0, "tau_app", "must be in [0, 1)");
  require(stage2_search == "coarse-to-fine" || stage2_search == "correlation" ||
              stage2_search == "exhaustive",
          "stage2_search", "must be coarse-to-fine, correlation or exhaustive");
  require(mask_edit.empty() || mask_edit.type() == CV_8U, "mask_edit", "must be 8-bit single channel");
}

namespace {
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

CleanJobResult runCleanJob(const std::vector<cv::Mat>& frames, const std::vector<std::string>& names,
                           const CleanJobOptions& options, const JobContext& ctx) {
  options.Check();
  const auto t_all = std::chrono::steady_clock::now();
  if (frames.size() < 3)
    throw InputError("sequence", "clean needs at least 3 frames (timelines and motion energy "
                                 "need a previous and a next frame), got " +
                                     std::to_string(frames.size()));
  CleanJobResult r;
  auto t0 = std::chrono::steady_clock::now();
  MosaicJobOptions mo = options.mosaic;
  mo.keep_warped = true;
  mo.seed = options.seed;
  r.mosaic = runMosaicJob(frames, names, mo, ctx.sub(0.0, 0.3));
  r.mosaic_ms = msSince(t0);
  const cv::Size S = r.mosaic.mosaic_size;
  if (!options.mask_edit.empty()) {
    if (options.mask_edit.size() != S)
      throw InputError("mask_edit", "the edited mask is " + std::to_string(options.mask_edit.cols) +
                                        "x" + std::to_string(options.mask_edit.rows) +
                                        " but the mosaic is " + std::to_string(S.width) + "x" +
                                        std::to_string(S.height));
    r.omega = options.mask_edit > 127;
  } else {
    r.omega = r.mosaic.mask.clone();
  }

  // §4.2.1 motion likelihood.
  t0 = std::chrono::steady_clock::now();
  inpaint::MotionOptions mopt;
  mopt.tau_motion = options.tau_motion;
  mopt.patch = options.patch;
  const inpaint::TimelineFrames tf =
      inpaint::prepareTimeline(r.mosaic.warped, S, mopt, ctx.sub(0.3, 0.36));
  r.mu = tf.mu;
  r.motion_ms = msSince(t0);

  // §4.2.2–4.2.3 appearance likelihood.
  t0 = std::chrono::steady_clock::now();
  inpaint::AppearanceOptions ao;
  ao.kind = inpaint::parseAppearance(options.appearance);
  ao.patch = options.patch;
  ao.pca_components = options.pca_components;
  ao.knn_k = options.knn_k;
  ao.knn_threshold = options.knn_threshold;
  ao.svm_gamma = options.svm_gamma;
  ao.seed = options.seed;
  std::unique_ptr<inpaint::AppearanceModel> app;
  inpaint::ColourModel colour;
  const JobContext learn = ctx.sub(0.36, 0.5);
  if (ao.kind == inpaint::Appearance::Ssd && !options.compare_classifiers) {
    app = inpaint::ssdAppearance(r.mosaic.median, r.omega, ao);
  } else {
    std::vector<geom::Homography> H;
    for (const auto& f : r.mosaic.frames) H.push_back(f.to_mosaic);
    // The homographies refer to the undistorted frames when a lens model was given.
    const std::vector<cv::Mat>& src = r.mosaic.undistorted.empty() ? frames : r.mosaic.undistorted;
    const inpaint::TrainingSet set = inpaint::automaticLabels(tf, src, H, r.mosaic.median,
                                                              r.omega, ao, learn.sub(0.0, 0.3));
    r.training_patches = set.raw.rows;
    for (int l : set.labels) r.training_positives += l;
    r.training_negatives = r.training_patches - r.training_positives;
    r.training_junctions = set.negatives_junctions;
    colour = inpaint::fitColourModel(set);
    if (options.compare_classifiers)
      r.classifier_errors = inpaint::compareClassifiers(set, ao, learn.sub(0.3, 0.6));
    if (ao.kind == inpaint::Appearance::Ssd)
      app = inpaint::ssdAppearance(r.mosaic.median, r.omega, ao);
    else
      app = inpaint::trainAppearance(set, ao, learn.sub(0.6, 1.0));
  }
  r.appearance = app->name;
  r.classifier_error = app->cv_error;
  r.learning_ms = msSince(t0);

  // §4.3 Stage 1.
  t0 = std::chrono::steady_clock::now();
  inpaint::Stage1Options s1;
  s1.T_motion = options.T_motion;
  s1.colour = colour;
  s1.tau_app = options.tau_app;
  const inpaint::Stage1Result st1 =
      inpaint::timelineInpaint(tf, r.mosaic.median, r.omega, *app, s1, ctx.sub(0.5, 0.8));
  r.stage1 = st1.image;
  r.omega_pixels = st1.target_pixels;
  r.stage1_pixels = st1.filled_pixels;
  r.stage1_app_gated = st1.app_gated;
  r.stage1_ms = msSince(t0);
  // The stage's final counts too (a fast Stage 1 publishes no throttled preview at all).
  ctx.publishPreview(r.stage1, inpaint::fillCounts("stage 1", st1.filled_pixels,
                                                   st1.target_pixels - st1.filled_pixels));

  // Stage 2.
  t0 = std::chrono::steady_clock::now();
  inpaint::Stage2Options s2;
  s2.patch = options.stage2_patch;
  s2.T_motion = options.T_motion;
  s2.blend = options.blend;
  s2.exclude = r.omega;
  s2.search = options.stage2_search == "exhaustive"    ? inpaint::ExemplarSearch::Exhaustive
              : options.stage2_search == "correlation" ? inpaint::ExemplarSearch::Correlation
                                                       : inpaint::ExemplarSearch::CoarseToFine;
  const inpaint::Stage2Result st2 =
      inpaint::spatialInpaint(tf, st1.image32, st1.source, st1.remaining, s2, ctx.sub(0.8, 1.0));
  r.clean = st2.image;
  r.source_frame = st2.source;
  r.stage2_pixels = st2.filled_pixels;
  r.unfilled_pixels = cv::countNonZero(r.source_frame == inpaint::kSourceUnfilled);
  r.stage2_ms = msSince(t0);
  r.stage2_search_ms = st2.search_ms;
  r.mosaic.undistorted.clear();
  r.mosaic.warped.clear();  // the frames are large; callers that need them run the mosaic job
  r.total_ms = msSince(t_all);
  ctx.publishPreview(r.clean, "clean");
  ctx.setProgress(1.0, "done");
  return r;
}

cv::Mat sourceFrameVisualization(const cv::Mat& source_frame, int frames) {
  cv::Mat out(source_frame.size(), CV_8UC3);
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      const int s = source_frame.at<int>(y, x);
      cv::Vec3b c;
      if (s >= 0) {
        const double a = frames > 1 ? double(s) / (frames - 1) : 0.0;  // blue -> yellow
        c = cv::Vec3b(cv::saturate_cast<uchar>(255 * (1 - a)), cv::saturate_cast<uchar>(60 + 180 * a),
                      cv::saturate_cast<uchar>(255 * a));
      } else if (s == inpaint::kSourceSpatial) {
        c = {0, 0, 230};
      } else if (s == inpaint::kSourceUnfilled) {
        c = {255, 0, 255};
      } else if (s == inpaint::kSourceMedian) {
        c = {128, 128, 128};
      } else {
        c = {0, 0, 0};
      }
      out.at<cv::Vec3b>(y, x) = c;
    }
  return out;
}

}  // namespace fl::pipeline
