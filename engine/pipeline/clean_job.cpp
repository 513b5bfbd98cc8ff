#include "engine/pipeline/clean_job.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/mosaic/lens.h"
#include "engine/core/memory.h"
#include "engine/inpaint/spatial_inpaint.h"
#include "engine/pipeline/full_resolution.h"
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
  require(likelihood_map_centres >= 1, "likelihood_map_centres", "must be >= 1");
  require(work_max_pixels == 0 || work_max_pixels >= 10'000, "work_max_pixels",
          "must be 0 (full resolution) or >= 10000 pixels");
}

inpaint::AppearanceOptions CleanJobOptions::appearanceOptions() const {
  inpaint::AppearanceOptions ao;
  ao.kind = inpaint::parseAppearance(appearance);
  ao.patch = patch;
  ao.pca_components = pca_components;
  ao.knn_k = knn_k;
  ao.knn_threshold = knn_threshold;
  ao.svm_gamma = svm_gamma;
  ao.seed = seed;
  return ao;
}

namespace {
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

CleanStage parseCleanStage(const std::string& name) {
  if (name == "registration") return CleanStage::Registration;
  if (name == "mask") return CleanStage::Mask;
  if (name == "stage1") return CleanStage::Stage1;
  if (name == "stage2") return CleanStage::Stage2;
  throw OptionError("from", "unknown stage '" + name + "' (expected registration, mask, stage1 or stage2)");
}

std::string toString(CleanStage s) {
  switch (s) {
    case CleanStage::Registration: return "registration";
    case CleanStage::Mask: return "mask";
    case CleanStage::Stage1: return "stage1";
    case CleanStage::Stage2: return "stage2";
  }
  return "registration";
}

std::size_t CleanCache::bytes() const {
  std::size_t b = 0;
  auto add = [&b](const cv::Mat& m) { b += m.total() * m.elemSize(); };
  for (const auto& w : mosaic.warped) { add(w.image); add(w.mask); }
  for (const auto& m : mosaic.undistorted) add(m);
  for (const auto* v : {&tf.image, &tf.valid, &tf.pmotion, &tf.patch_motion, &tf.patch_valid})
    for (const auto& m : *v) add(m);
  add(stage1.image32);
  add(stage1.fill_step);
  add(mosaic.median);
  return b;
}

namespace {

double frameChecksum(const cv::Mat& f) {
  const cv::Scalar s = cv::sum(f);
  return s[0] + 3.0 * s[1] + 7.0 * s[2] + 13.0 * s[3];
}

// Why `cache` cannot serve a re-run from `from` with these inputs (empty: it can).
std::string cacheMismatch(const CleanCache& c, const std::vector<cv::Mat>& frames,
                          const std::vector<std::string>& names, const CleanJobOptions& o,
                          CleanStage from, CleanStage& fallback) {
  fallback = CleanStage::Registration;
  if (c.names.size() != frames.size()) return "the number of frames changed";
  for (std::size_t t = 0; t < frames.size(); ++t) {
    const std::string nm = t < names.size() ? names[t] : "frame " + std::to_string(t);
    if (c.names[t] != nm) return "the frames changed (" + nm + ")";
    if (c.sizes[t] != frames[t].size() || c.checksums[t] != frameChecksum(frames[t]))
      return "the pixels of " + nm + " changed";
  }
  MosaicJobOptions a = c.mosaic_options, b = o.mosaic;
  a.seed = b.seed = 0;  // the clean job's seed is compared below
  a.threshold = b.threshold;
  a.majority_size = b.majority_size;
  a.keep_warped = b.keep_warped;
  if (!(a == b) || c.options.seed != o.seed) return "the registration options changed";
  fallback = CleanStage::Mask;
  if (from == CleanStage::Mask) return {};
  const CleanJobOptions& p = c.options;
  if (c.mosaic_options.threshold != o.mosaic.threshold || c.mosaic_options.majority_size != o.mosaic.majority_size)
    return "the MAD mask options changed";
  if (p.appearance != o.appearance || p.patch != o.patch || p.tau_motion != o.tau_motion ||
      p.pca_components != o.pca_components || p.knn_k != o.knn_k || p.knn_threshold != o.knn_threshold ||
      p.svm_gamma != o.svm_gamma || p.compare_classifiers != o.compare_classifiers ||
      p.likelihood_map_centres != o.likelihood_map_centres || p.likelihood_maps != o.likelihood_maps)
    return "the building-likelihood options changed";
  fallback = CleanStage::Stage1;
  if (from == CleanStage::Stage1) return {};
  if (p.T_motion != o.T_motion || p.tau_app != o.tau_app) return "the Stage 1 options changed";
  return {};
}

}  // namespace

namespace {
CleanJobResult runCleanJobAt(const std::vector<cv::Mat>& frames, const std::vector<std::string>& names,
                             const CleanJobOptions& options, const JobContext& ctx,
                             const CleanRerun& rerun);
}  // namespace

CleanJobResult runCleanJob(const std::vector<cv::Mat>& frames, const std::vector<std::string>& names,
                           const CleanJobOptions& options, const JobContext& ctx,
                           const CleanRerun& rerun) {
  options.Check();
  const double s = frames.empty() ? 1.0 : workingScale(frames[0].size(), options.work_max_pixels);
  const mosaic::RadialDistortion lens{options.mosaic.k1, options.mosaic.k2, options.mosaic.focal_px};
  if (s >= 1.0 || !options.mask_edit.empty() || options.keep_cache ||
      rerun.from != CleanStage::Registration || lens.active())
    return runCleanJobAt(frames, names, options, ctx, rerun);
  const auto t0 = std::chrono::steady_clock::now();
  ctx.info("clean: deciding at " + std::to_string(int(std::lround(s * 100))) +
           "% of the frames' size, composing at full resolution");
  std::vector<cv::Mat> small(frames.size());
  for (std::size_t t = 0; t < frames.size(); ++t) {
    ctx.throwIfCancelled();
    if (frames[t].empty()) throw InputError(t < names.size() ? names[t] : "frame " + std::to_string(t), "is empty");
    cv::resize(frames[t], small[t], {}, s, s, cv::INTER_AREA);
  }
  CleanJobOptions o = options;
  o.work_max_pixels = 0;
  o.mosaic.max_mosaic_pixels = std::max(1, static_cast<int>(options.mosaic.max_mosaic_pixels * s * s));
  CleanJobResult r = runCleanJobAt(small, names, o, ctx.sub(0.0, 0.85), rerun);
  small.clear();
  const auto t1 = std::chrono::steady_clock::now();
  composeAtFullResolution(r, frames, s, resolveMemoryBudget(options.mosaic.memory_budget), ctx.sub(0.85, 1.0));
  r.work_scale = s;
  r.compose_ms = msSince(t1);
  r.total_ms = msSince(t0);
  ctx.setProgress(1.0, "done");
  return r;
}

namespace {
CleanJobResult runCleanJobAt(const std::vector<cv::Mat>& frames, const std::vector<std::string>& names,
                             const CleanJobOptions& options, const JobContext& ctx,
                             const CleanRerun& rerun) {
  options.Check();
  const auto t_all = std::chrono::steady_clock::now();
  if (rerun.from != CleanStage::Registration) ctx.setProgress(0.0, "reusing the cache");
  if (frames.size() < 3)
    throw InputError("sequence", "clean needs at least 3 frames (timelines and motion energy "
                                 "need a previous and a next frame), got " +
                                     std::to_string(frames.size()));
  const CleanStage from = rerun.from;
  const CleanCache* cached = rerun.cache.get();
  if (from != CleanStage::Registration) {
    if (!cached)
      throw InputError("rerun", "cannot re-run from " + toString(from) +
                                    ": no earlier run is cached; run from registration");
    CleanStage fallback;
    const std::string why = cacheMismatch(*cached, frames, names, options, from, fallback);
    if (!why.empty())
      throw InputError("rerun", "cannot re-run from " + toString(from) + ": " + why +
                                    " since the cached run; re-run from " + toString(fallback));
  }
  auto cache = std::make_shared<CleanCache>();
  CleanJobResult r;
  if (from != CleanStage::Registration && cached->summary) {
    r = *cached->summary;  // counts and timings of the reused stages
    r.mosaic = cached->mosaic;
  }
  r.started_from = from;
  r.cache.reset();
  // Timings are this run's: a reused stage took no time.
  if (from >= CleanStage::Mask) r.mosaic_ms = r.motion_ms = 0.0;
  if (from >= CleanStage::Stage1) r.learning_ms = r.likelihood_map_ms = 0.0;
  if (from >= CleanStage::Stage2) r.stage1_ms = 0.0;
  std::vector<std::string> reused;

  // §4.1 registration, warping (and with it median, MAD, Ω).
  auto t0 = std::chrono::steady_clock::now();
  MosaicJobOptions mo = options.mosaic;
  mo.keep_warped = true;
  mo.seed = options.seed;
  if (from == CleanStage::Registration) {
    r.mosaic = runMosaicJob(frames, names, mo, ctx.sub(0.0, 0.3));
    r.mosaic_ms = msSince(t0);
  } else if (from == CleanStage::Mask) {
    reused.push_back("registration");
    ctx.info("clean: re-run from the mask: reusing the cached registration and warped frames");
    r.mosaic.warped = cached->mosaic.warped;  // shared pixels, read only
    remaskMosaic(r.mosaic, mo, ctx.sub(0.0, 0.3));
    r.mosaic_ms = msSince(t0);
  } else {
    reused.push_back("registration");
    reused.push_back("median/MAD/Ω");
  }
  const cv::Size S = r.mosaic.mosaic_size;
  if (r.mosaic.frames.size() < 3) {
    std::string why;
    for (const auto& d : r.mosaic.dropped) why += "; dropped " + d.name + ": " + d.reason;
    throw InputError("sequence", "clean needs at least 3 registered frames, " +
                                     std::to_string(r.mosaic.frames.size()) + " of " +
                                     std::to_string(frames.size()) + " registered" + why);
  }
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

  // §4.2.1 motion likelihood: depends on the warped frames only.
  t0 = std::chrono::steady_clock::now();
  inpaint::MotionOptions mopt;
  mopt.tau_motion = options.tau_motion;
  mopt.patch = options.patch;
  {
    // The timelines get the budget less what is held already (the input frames, the W_t) and
    // what Stage 1 and 2 add on the canvas (float image, source, confidence, front, ... ~64
    // bytes a pixel, and the Stage 1 step map with its copy in the result, 8).
    double held = 72.0 * double(S.area());
    for (const auto& f : frames) held += double(f.total() * f.elemSize());
    for (const auto& w : r.mosaic.warped) held += double(w.image.total() * w.image.elemSize() + w.mask.total());
    const double left = double(resolveMemoryBudget(options.mosaic.memory_budget)) - held;
    mopt.memory_budget = static_cast<std::int64_t>(std::max(1.0, left));
  }
  if (from == CleanStage::Registration || cached->tf.patch != options.patch ||
      cached->tf.tau_motion != options.tau_motion) {
    cache->tf = inpaint::prepareTimeline(r.mosaic.warped, S, mopt, ctx.sub(0.3, 0.36));
    r.motion_ms = msSince(t0);
  } else {
    cache->tf = cached->tf;  // shallow: the cached Mats are never written
  }
  const inpaint::TimelineFrames& tf = cache->tf;
  r.mu = tf.mu;
  // The timelines hold every W_t from here on: the roi-sized warps are not read again unless
  // the cache keeps them for a re-run (on a 21-frame walk they are a few hundred MB).
  if (!options.keep_cache) {
    r.mosaic.warped.clear();
    r.mosaic.warped.shrink_to_fit();
  }

  // §4.2.2–4.2.3 appearance likelihood (trained on the Ω in use).
  std::shared_ptr<const inpaint::AppearanceModel> app;
  inpaint::ColourModel colour;
  if (from <= CleanStage::Mask) {
    t0 = std::chrono::steady_clock::now();
    const inpaint::AppearanceOptions ao = options.appearanceOptions();
    const JobContext learn = ctx.sub(0.36, 0.47);
    r.training_patches = r.training_positives = r.training_negatives = r.training_junctions = 0;
    r.classifier_errors.clear();
    if (ao.kind == inpaint::Appearance::Ssd && !options.compare_classifiers) {
      app = inpaint::ssdAppearance(r.mosaic.median, r.omega, ao);
    } else {
      std::vector<geometry::Homography> H;
      for (const auto& f : r.mosaic.frames) H.push_back(f.to_mosaic);
      // The homographies refer to the undistorted frames when a lens model was given, and to
      // the registered frames only.
      const std::vector<cv::Mat>& all = r.mosaic.undistorted.empty() ? frames : r.mosaic.undistorted;
      std::vector<cv::Mat> src;
      for (int t : r.mosaic.kept) src.push_back(all[static_cast<std::size_t>(t)]);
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
    r.learning_ms = msSince(t0);
    // The building likelihood as images (B, p_app, p_motion of the best view), shown live.
    r.likelihood = {};
    r.likelihood_map_ms = 0.0;
    if (options.likelihood_maps) {
      t0 = std::chrono::steady_clock::now();
      inpaint::LikelihoodMapOptions lo;
      lo.max_centres = options.likelihood_map_centres;
      // The SSD likelihood is a band search per patch (~1 ms, 100x a classifier): a coarse map.
      if (ao.kind == inpaint::Appearance::Ssd) lo.max_centres = std::max(1, lo.max_centres / 64);
      r.likelihood = inpaint::likelihoodMaps(tf, *app, lo, ctx.sub(0.47, 0.5));
      r.likelihood_map_ms = msSince(t0);
      ctx.publishPreview(inpaint::likelihoodVisualization(r.likelihood.building), kLikelihoodPreviewLabel);
    }
  } else {
    reused.push_back("building likelihood");
    app = cached->appearance;
    colour = cached->colour;
    r.likelihood = cached->likelihood;
  }
  r.appearance = app->name;
  r.classifier_error = app->cv_error;

  // §4.3 Stage 1.
  const cv::Mat median32 = [&] {
    cv::Mat m;
    r.mosaic.median.convertTo(m, CV_32FC3, 1.0 / 255.0);
    return m;
  }();
  inpaint::Stage1Result st1;
  if (from <= CleanStage::Stage1) {
    if (from == CleanStage::Stage1)
      ctx.info("clean: re-run from Stage 1: reusing the cached registration, median/MAD/Ω and "
               "building likelihood; Ω is the one in use" +
               std::string(options.mask_edit.empty() ? "" : " (edited)"));
    t0 = std::chrono::steady_clock::now();
    inpaint::Stage1Options s1;
    s1.T_motion = options.T_motion;
    s1.colour = colour;
    s1.tau_app = options.tau_app;
    st1 = inpaint::timelineInpaint(tf, r.mosaic.median, r.omega, *app, s1, ctx.sub(0.5, 0.8));
    r.stage1_ms = msSince(t0);
  } else {
    // Stage 2 only: the cached Stage 1 where the Ω in use still holds it, the median outside
    // Ω, everything else in Ω a hole.
    reused.push_back("Stage 1");
    ctx.info("clean: re-run from Stage 2: reusing the cached registration, median/MAD/Ω, "
             "building likelihood and Stage 1");
    const inpaint::Stage1Result& c1 = cached->stage1;
    st1.image32 = c1.image32.clone();
    st1.source = c1.source.clone();
    st1.fill_step = c1.fill_step.clone();
    st1.remaining = cv::Mat::zeros(S, CV_8U);
    int target = 0, filled = 0;
    for (int y = 0; y < S.height; ++y)
      for (int x = 0; x < S.width; ++x) {
        int& src = st1.source.at<int>(y, x);
        if (src == inpaint::kSourceNotImaged) continue;
        const bool inOmega = r.omega.at<uchar>(y, x) != 0;
        if (!inOmega) {
          st1.image32.at<cv::Vec3f>(y, x) = median32.at<cv::Vec3f>(y, x);
          src = inpaint::kSourceMedian;
          if (!st1.fill_step.empty()) st1.fill_step.at<int>(y, x) = -1;
          continue;
        }
        ++target;
        if (src >= 0) {
          ++filled;
        } else {
          if (!st1.fill_step.empty()) st1.fill_step.at<int>(y, x) = -1;
          st1.image32.at<cv::Vec3f>(y, x) = median32.at<cv::Vec3f>(y, x);
          src = inpaint::kSourceUnfilled;
          st1.remaining.at<uchar>(y, x) = 255;
        }
      }
    st1.target_pixels = target;
    st1.filled_pixels = filled;
    st1.app_gated = c1.app_gated;
    st1.image32.convertTo(st1.image, CV_8UC3, 255.0);
  }
  r.stage1 = st1.image;
  r.omega_pixels = st1.target_pixels;
  r.stage1_pixels = st1.filled_pixels;
  r.stage1_app_gated = st1.app_gated;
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
  // Frame indices of the source map are the input's (dropped frames included), as the user
  // numbers them.
  r.source_frame = st2.source.clone();
  r.stage1_step = st1.fill_step.clone();
  if (!r.stage1_step.empty()) r.stage1_step.setTo(-1, r.source_frame < 0);  // Stage 2 took them
  for (int y = 0; y < S.height; ++y) {
    int* row = r.source_frame.ptr<int>(y);
    for (int x = 0; x < S.width; ++x)
      if (row[x] >= 0) row[x] = r.mosaic.kept[static_cast<std::size_t>(row[x])];
  }
  r.stage2_pixels = st2.filled_pixels;
  r.unfilled_pixels = cv::countNonZero(r.source_frame == inpaint::kSourceUnfilled);
  r.stage2_ms = msSince(t0);
  r.stage2_search_ms = st2.search_ms;
  r.stage2_search_cpu_ms = st2.search_cpu_ms;
  for (std::size_t i = 0; i < reused.size(); ++i) r.reused += (i ? ", " : "") + reused[i];
  r.total_ms = msSince(t_all);

  if (options.keep_cache) {
    cache->names.clear();
    for (std::size_t t = 0; t < frames.size(); ++t)
      cache->names.push_back(t < names.size() ? names[t] : "frame " + std::to_string(t));
    for (const auto& f : frames) {
      cache->sizes.push_back(f.size());
      cache->checksums.push_back(frameChecksum(f));
    }
    cache->mosaic_options = options.mosaic;
    cache->options = options;
    cache->options.mask_edit = cv::Mat();
    cache->mosaic = r.mosaic;  // with the warped frames
    cache->appearance = app;
    cache->colour = colour;
    cache->likelihood = r.likelihood;
    cache->omega = r.omega;
    cache->stage1 = std::move(st1);
    auto summary = std::make_shared<CleanJobResult>(r);
    summary->mosaic = MosaicJobResult();  // the cache holds it
    summary->cache.reset();
    cache->summary = std::move(summary);
    r.cache = std::move(cache);
  }
  r.mosaic.undistorted.clear();
  r.mosaic.warped.clear();  // the frames are large; callers that need them run the mosaic job
  // No preview of the finished clean: the result lands right after, and the last preview stays
  // the fill counts of the last stage (the editor shows them until the result replaces them).
  ctx.setProgress(1.0, "done");
  return r;
}

}  // namespace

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
