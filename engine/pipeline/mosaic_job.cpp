#include "engine/pipeline/mosaic_job.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include <opencv2/core/utility.hpp>

#include "engine/core/error.h"
#include "engine/core/memory.h"
#include "engine/geometry/rectify.h"
#include "engine/mosaic/bundle_adjust.h"
#include "engine/mosaic/lens.h"
#include "engine/mosaic/plane_align.h"
#include "engine/mosaic/pollution.h"
#include "engine/mosaic/registration.h"
#include "engine/mosaic/timeline.h"

namespace fl::pipeline {

void MosaicJobOptions::Check() const {
  mosaic::parseFeatureType(features);
  require(estimator == "ransac" || estimator == "magsac", "estimator",
          "unknown estimator '" + estimator + "' (expected ransac or magsac)");
  mosaic::parseMadThreshold(threshold);
  require(max_features >= 50 && max_features <= 100000, "max_features", "must be in [50, 100000]");
  require(ransac_reproj_px > 0.0 && ransac_reproj_px < 100.0, "ransac_reproj_px",
          "must be in (0, 100) px");
  require(reference >= -1, "reference", "must be -1 (middle frame) or a frame index");
  require(max_mosaic_pixels > 0, "max_mosaic_pixels", "must be > 0");
  require(omega_noise_k >= 0.0 && omega_noise_k <= 100.0, "omega_noise_k", "must be in [0, 100]");
  require(omega_shift_px >= 0.0 && omega_shift_px <= 20.0, "omega_shift_px", "must be in [0, 20] px");
  require(max_unanchored_perspective == 0.0 || max_unanchored_perspective > 1.0, "max_unanchored_perspective",
          "must be 0 (off) or > 1");
  require(memory_budget >= 0, "memory_budget", "must be >= 0 bytes (0: half the machine's RAM)");
  require(reconnect_attempts >= 0 && reconnect_attempts <= 100, "reconnect_attempts", "must be in [0, 100]");
  mosaic::parseRobustLoss(ba_loss);
  mosaic::RadialDistortion{k1, k2, focal_px}.Check();
  require(ba_loss_scale_px > 0.0, "ba_loss_scale_px", "must be > 0 px");
  require(ba_span >= 1 && ba_span <= 16, "ba_span", "must be in [1, 16] frames");
  require(majority_size >= 1 && majority_size % 2 == 1, "majority_size", "must be odd and >= 1");
  require(mad_tolerance_px >= 0 && mad_tolerance_px <= 10, "mad_tolerance_px", "must be in [0, 10] px");
  parallax.Check();
  require(plane_align_scale > 0.05 && plane_align_scale <= 1.0, "plane_align_scale", "must be in (0.05, 1]");
}

namespace {

// Drops the first or the last frame (the larger footprint of the two, never the reference)
// while the canvas exceeds max_pixels: the oblique ends of a walk are what blows a mosaic up,
// and dropping an end keeps the pairs (i, i+1) consistent. Keeps reg, the frame lists and the
// pre-adjustment homographies in step. It stops at 2 frames: if those do not fit either,
// mosaicGeometry's error names the limit.
void dropOversizedFrames(mosaic::SequenceRegistration& reg, std::vector<cv::Mat>& frames,
                         std::vector<std::string>& names, std::vector<geometry::Homography>& refined,
                         cv::Size size, std::int64_t max_pixels, const JobContext& ctx) {
  while (frames.size() > 2) {
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    const int last = static_cast<int>(frames.size()) - 1;
    for (int t = 0; t <= last; ++t) {
      const cv::Rect2d b = geometry::mappedBounds(reg.to_reference[t], size);
      x0 = std::min(x0, b.x);
      y0 = std::min(y0, b.y);
      x1 = std::max(x1, b.x + b.width);
      y1 = std::max(y1, b.y + b.height);
    }
    const double a0 = reg.reference == 0 ? -1.0 : geometry::mappedBounds(reg.to_reference[0], size).area();
    const double a1 = reg.reference == last ? -1.0 : geometry::mappedBounds(reg.to_reference[last], size).area();
    const int largest = a0 >= a1 ? 0 : last;
    const double w = std::ceil(x1) - std::floor(x0), h = std::ceil(y1) - std::floor(y0);
    if (std::isfinite(w * h) && w * h <= static_cast<double>(max_pixels) && w <= 1e6 && h <= 1e6) return;
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "its footprint makes the mosaic %.0fx%.0f = %.0f pixels (limit %lld)", w, h, w * h,
                  static_cast<long long>(max_pixels));
    const int input = reg.kept[largest];
    reg.dropped.push_back({input, names[largest], buf});
    ctx.warn("dropped frame " + std::to_string(input) + " (" + names[largest] + "): " + buf);
    std::sort(reg.dropped.begin(), reg.dropped.end(),
              [](const mosaic::DroppedFrame& a, const mosaic::DroppedFrame& b) { return a.index < b.index; });
    // Its pair residuals go with it: pairs are only reported from here on.
    frames.erase(frames.begin() + largest);
    names.erase(names.begin() + largest);
    refined.erase(refined.begin() + largest);
    reg.to_reference.erase(reg.to_reference.begin() + largest);
    reg.chained.erase(reg.chained.begin() + largest);
    reg.frame_rms_px.erase(reg.frame_rms_px.begin() + largest);
    if (largest < static_cast<int>(reg.direct_shift_px.size())) {
      reg.direct_shift_px.erase(reg.direct_shift_px.begin() + largest);
      reg.direct_inliers.erase(reg.direct_inliers.begin() + largest);
    }
    reg.kept.erase(reg.kept.begin() + largest);
    // Its pair with its neighbour goes with it; the others are re-indexed.
    reg.pairs.erase(reg.pairs.begin() + (largest == 0 ? 0 : largest - 1));
    for (int i = 0; i < static_cast<int>(reg.pairs.size()); ++i) {
      reg.pairs[i].a = i;
      reg.pairs[i].b = i + 1;
    }
    if (largest < reg.reference) --reg.reference;
  }
}

}  // namespace

void remaskMosaic(MosaicJobResult& r, const MosaicJobOptions& options, const JobContext& ctx) {
  // 3) Timelines: median and MAD (§4.1.2).
  mosaic::MedianMad mm = mosaic::medianMadMosaic(
      r.warped, r.mosaic_size, ctx.sub(0.0, options.mad_tolerance_px > 0 ? 0.6 : 0.9));
  ctx.throwIfCancelled();
  if (options.mad_tolerance_px > 0)
    mm.mad = mosaic::tolerantMad(r.warped, mm.median, mm.coverage, options.mad_tolerance_px, ctx.sub(0.6, 0.9));

  // 4) Omega: MAD outliers + majority smoothing.
  ctx.sub(0.9, 1.0).setProgress(0.0, "mask");
  mosaic::PollutionOptions po;
  po.threshold = mosaic::parseMadThreshold(options.threshold);
  po.majority_size = options.majority_size;
  cv::Mat floor;
  r.omega_noise = 0.0;
  if (options.omega_noise_k > 0.0) {
    const mosaic::PollutionFloor f =
        mosaic::pollutionFloor(mm.median, mm.mad, mm.coverage, options.omega_noise_k, options.omega_shift_px);
    floor = f.floor;
    r.omega_noise = f.noise;
  }
  const mosaic::Pollution pol = mosaic::pollutionMask(mm.mad, mm.coverage, po, floor);
  r.median = mm.median;
  r.mad = mm.mad;
  r.coverage = mm.coverage;
  r.mask = pol.mask;
  r.mad_threshold = pol.threshold;
  r.polluted_fraction = pol.polluted_fraction;
  r.mad_polluted_fraction = pol.polluted_fraction;
  r.parallax_applied = false;
  // 4b) Ω revised by parallax: static structure off the facade plane is not pollution.
  const int N = static_cast<int>(r.warped.size());
  if (options.parallax_omega && N >= 3 && static_cast<int>(r.frames.size()) == N &&
      r.frame_size.area() > 0 && mm.median.type() == CV_8UC3) {
    std::vector<geometry::Homography> toMosaic;
    for (const FrameRegistration& f : r.frames) toMosaic.push_back(f.to_mosaic);
    // The registration's ground row is in reference-frame coordinates.
    int groundRow = -1;
    if (r.ground_row > 0 && r.reference >= 0 && r.reference < N) {
      const cv::Point2d g = geometry::mapPoint(toMosaic[r.reference], {0.5 * r.frame_size.width, double(r.ground_row)});
      if (std::isfinite(g.y)) groundRow = static_cast<int>(std::lround(g.y));
    }
    mosaic::ParallaxOmega px;
    try {
      px = mosaic::parallaxOmega(r.warped, mm.median, mm.coverage, pol.mask, pol.threshold, toMosaic,
                                 r.reference, r.frame_size, groundRow, options.majority_size, options.parallax,
                                 resolveMemoryBudget(options.memory_budget), ctx.sub(0.9, 0.99));
    } catch (const BudgetError& e) {
      // A refinement of Ω, not the job: over the budget the MAD's Ω stands.
      ctx.warn(std::string("parallax revision of Ω skipped: ") + e.what());
      px.mask = cv::Mat();
    }
    if (!px.mask.empty()) {
      r.mask = px.mask;
      r.polluted_fraction = px.polluted_fraction;
      r.parallax_applied = true;
      r.parallax_removed_behind = px.removed_behind;
      r.parallax_removed_ground = px.removed_ground;
      r.parallax_added_front = px.added_front;
      r.parallax_kept_front = px.kept_front;
      r.parallax_seconds = px.seconds;
      char buf[240];
      std::snprintf(buf, sizeof buf,
                    "parallax: Ω %.1f %% -> %.1f %% (released %.1f %% behind/on the plane, %.1f %% ground; "
                    "%.1f %% kept, %.1f %% added in front), %.1f s",
                    100.0 * pol.polluted_fraction, 100.0 * px.polluted_fraction, 100.0 * px.removed_behind,
                    100.0 * px.removed_ground, 100.0 * px.kept_front, 100.0 * px.added_front, px.seconds);
      ctx.info(buf);
    }
  }
  r.mad_vis = mosaic::madVisualization(mm.mad, pol.threshold);
  ctx.setProgress(1.0, "mask");
}

MosaicJobResult runMosaicJob(const std::vector<cv::Mat>& frames,
                             const std::vector<std::string>& names,
                             const MosaicJobOptions& options, const JobContext& ctx) {
  options.Check();
  const int NI = static_cast<int>(frames.size());
  if (NI < 2) throw InputError("sequence", "a mosaic needs at least 2 frames, got " + std::to_string(NI));
  std::vector<std::string> nm = names;
  for (int t = static_cast<int>(nm.size()); t < NI; ++t) nm.push_back("frame " + std::to_string(t));
  for (int t = 0; t < NI; ++t) {
    if (frames[t].empty()) throw InputError(nm[t], "frame " + std::to_string(t) + " is empty");
    if (frames[t].type() != CV_8UC3 && frames[t].type() != CV_8UC1)
      throw InputError(nm[t], "frame " + std::to_string(t) + " is not 8-bit gray or BGR");
    if (frames[t].type() != frames[0].type())
      throw InputError(nm[t], "frame " + std::to_string(t) + " has a different type than frame 0");
  }

  // 0) Radial undistortion (when k1/k2 are given): every later stage sees pinhole frames.
  const mosaic::RadialDistortion lens{options.k1, options.k2, options.focal_px};
  std::vector<cv::Mat> undistorted;
  if (lens.active()) {
    ctx.setProgress(0.0, "undistorting");
    undistorted = mosaic::undistortFrames(frames, lens);
    ctx.throwIfCancelled();
  }
  const std::vector<cv::Mat>& in = lens.active() ? undistorted : frames;

  // 1) Registration (§4.1.1).
  mosaic::RegistrationOptions ro;
  ro.features = mosaic::parseFeatureType(options.features);
  ro.max_features = options.max_features;
  ro.ransac_reproj_px = options.ransac_reproj_px;
  ro.estimator = options.estimator == "magsac" ? mosaic::HomographyEstimator::Magsac
                                               : mosaic::HomographyEstimator::Ransac;
  ro.reference = options.reference;
  ro.refine = options.refine;
  ro.direct_to_reference = options.direct_to_reference;
  ro.mask_ground = options.mask_ground;
  ro.max_unanchored_perspective = options.max_unanchored_perspective;
  ro.wide_baseline_fallback = options.wide_baseline_fallback;
  ro.anchor_to_neighbours = options.anchor_to_neighbours;
  ro.reconnect_attempts = options.reconnect_attempts;
  ro.seed = options.seed;
  ro.memory_budget = options.memory_budget;
  const std::int64_t budget = resolveMemoryBudget(options.memory_budget);
  mosaic::SequenceRegistration reg =
      mosaic::registerSequence(in, nm, ro, ctx.sub(0.0, options.bundle_adjust ? 0.45 : 0.5));
  // From here on only the registered frames (reg.kept) take part.
  std::vector<cv::Mat> kin;
  std::vector<std::string> knm;
  for (int t : reg.kept) {
    kin.push_back(in[t]);
    knm.push_back(nm[t]);
  }

  // 1b) Bundle adjustment over multi-frame tracks (§4.1.1).
  MosaicJobResult r;
  std::vector<geometry::Homography> refined = reg.to_reference;
  if (options.bundle_adjust) {
    const auto t0 = std::chrono::steady_clock::now();
    mosaic::BundleAdjustOptions bo;
    bo.loss = mosaic::parseRobustLoss(options.ba_loss);
    bo.loss_scale_px = options.ba_loss_scale_px;
    bo.span = options.ba_span;
    const JobContext bctx = ctx.sub(0.45, 0.5);
    const std::vector<mosaic::Track> tracks = mosaic::buildTracks(kin, reg, bo, bctx);
    const mosaic::BundleAdjustResult ba =
        mosaic::bundleAdjust(tracks, reg.to_reference, reg.reference, in[0].size(), bo, bctx);
    std::vector<mosaic::Track> kept;
    for (int k : ba.kept) kept.push_back(tracks[static_cast<std::size_t>(k)]);
    r.track_rms_initial_px = mosaic::trackRms(kept, reg.chained);
    r.track_rms_refined_px = ba.rms_before_px;
    r.track_rms_bundle_adjusted_px = ba.rms_after_px;
    r.bundle_adjusted = ba.applied;
    r.ba_tracks = ba.tracks;
    r.ba_observations = ba.observations;
    r.ba_iterations = ba.iterations;
    r.ba_rejected_tracks = ba.rejected_tracks;
    refined = reg.to_reference;
    if (ba.applied) reg.to_reference = ba.to_reference;
    r.ba_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  r.rms_bundle_adjusted_px = mosaic::pairResidual(reg, reg.to_reference, &reg.frame_rms_px);

  // 1c) Optional rectification (§4.1.1 footnote), from the reference frame's vanishing points.
  if (options.rectify) {
    ctx.setProgress(0.5, "rectifying");
    geometry::Rectification rec;
    try {
      rec = geometry::estimateRectification(kin[reg.reference]);
    } catch (const InputError& e) {
      throw InputError(knm[reg.reference], "cannot rectify the mosaic from the reference frame " +
                                              std::to_string(reg.kept[reg.reference]) + ": " + e.what());
    }
    for (auto& H : reg.to_reference) H = geometry::normalized(rec.H * H);
    for (auto& H : refined) H = geometry::normalized(rec.H * H);
    r.rectified = true;
    r.rectification = rec.H;
    r.rectification_metric = rec.metric;
  }

  // 2) Mosaic geometry and stabilised frames W_t. A frame whose footprint blows the canvas up
  //    past max_mosaic_pixels (an oblique first or last frame) is dropped, largest first.
  const JobContext warping = ctx.sub(0.5, 0.58);
  warping.setProgress(0.0, "warping");
  dropOversizedFrames(reg, kin, knm, refined, in[0].size(), options.max_mosaic_pixels, ctx);
  const int N = static_cast<int>(kin.size());
  const mosaic::MosaicGeometry geo =
      mosaic::mosaicGeometry(reg.to_reference, in[0].size(), knm, options.max_mosaic_pixels);
  // The canvas-sized results (median 3-4, MAD 4, coverage 2, Ω and its display 2, the
  // majority filter's and the MAD threshold's temporaries ~8 bytes a pixel) and the W_t
  // (image + mask per footprint pixel), before any of them is allocated.
  {
    double bytes = 20.0 * double(geo.size.area());
    for (int t = 0; t < N; ++t)
      bytes += double(in[0].elemSize() + 1) * geometry::mappedBounds(geo.to_mosaic[t], in[0].size()).area();
    checkBudget(bytes, budget, "sequence",
                "the " + std::to_string(geo.size.width) + "x" + std::to_string(geo.size.height) +
                    " mosaic of " + std::to_string(N) + " frames");
  }
  std::vector<mosaic::WarpedFrame> warped(N);
  for (int t = 0; t < N; ++t) {
    warping.throwIfCancelled();
    warped[t] = mosaic::warpFrame(kin[t], geo.to_mosaic[t], geo.size);
    warping.setProgress(double(t + 1) / N, "warping");
  }
  std::vector<cv::Vec3d> exposure(static_cast<std::size_t>(N), cv::Vec3d(1, 1, 1));
  if (options.exposure_compensation) {
    exposure = options.exposure_to_median
                   ? mosaic::estimateExposureToMedian(warped, reg.reference, geo.size)
                   : mosaic::estimateExposure(warped, reg.reference);
    for (int t = 0; t < N; ++t) mosaic::compensateExposure(warped[t], exposure[t]);
  }
  // 2b) Dense alignment on the dominant plane: what the sparse chain left (matches on the
  //     ground, ornaments, side walls pull each pair's homography off the facade) is flagged
  //     as pollution at every window edge otherwise (§4.1.2).
  std::vector<geometry::Homography> toMosaic = geo.to_mosaic;
  if (options.plane_align && N >= 3) {
    const auto t0 = std::chrono::steady_clock::now();
    mosaic::PlaneAlignOptions pa;
    pa.scale = options.plane_align_scale;
    const mosaic::PlaneAlignResult al = mosaic::alignToDominantPlane(
        warped, kin, geo.to_mosaic, exposure, geo.size, pa, budget, ctx.sub(0.58, 0.62));
    toMosaic = al.to_mosaic;
    r.plane_aligned_frames = al.corrected;
    r.plane_shift_px = al.shift_px;
    r.plane_inlier_share = al.inlier_share;
    r.plane_region_fraction = al.region_fraction;
    r.plane_align_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ctx.info("plane alignment: " + std::to_string(al.corrected) + " of " + std::to_string(N) +
             " frames moved onto the facade plane (" + std::to_string(int(100.0 * al.region_fraction + 0.5)) +
             " % of the mosaic agrees across frames)");
  }
  ctx.publishPreview(warped[reg.reference].fullImage(geo.size), "reference frame");

  // 3) + 4) Timelines: median, MAD and Ω (§4.1.2); the parallax revision needs the frames'
  //    homographies, the reference and the ground row first.
  r.mosaic_size = geo.size;
  r.frame_size = in[0].size();
  r.warped = std::move(warped);
  r.reference = reg.reference;
  r.offset = geo.offset;
  r.ground_row = reg.ground_row;
  r.frames.resize(N);
  for (int t = 0; t < N; ++t) r.frames[t].to_mosaic = toMosaic[t];
  remaskMosaic(r, options, ctx.sub(0.62, 1.0));
  r.rms_chained_px = reg.rms_chained_px;
  r.rms_refined_px = reg.rms_refined_px;
  r.direct_registered = reg.direct_registered;
  r.direct_wide = reg.direct_wide;
  r.pairs_wide = reg.pairs_wide;
  r.direct_via_neighbour = reg.direct_via_neighbour;
  r.ground_row = reg.ground_row;
  r.kept = reg.kept;
  r.dropped = reg.dropped;
  r.frames.resize(N);
  for (int t = 0; t < N; ++t) {
    FrameRegistration& f = r.frames[t];
    f.name = knm[t];
    f.to_mosaic = toMosaic[t];
    f.to_mosaic_refined = geometry::normalized(geometry::translation(geo.offset.x, geo.offset.y) * refined[t]);
    // Pair with the previous frame (t-1, t); frame 0 reports its pair with frame 1.
    const auto& p = reg.pairs[t == 0 ? 0 : t - 1];
    f.matches = p.matches;
    f.inliers = p.inliers;
    f.rms_px = reg.frame_rms_px[t];
  }
  for (const auto& p : reg.pairs) {
    r.pair_points_a.push_back(p.pts_a);
    r.pair_points_b.push_back(p.pts_b);
  }
  r.exposure = exposure;
  if (!options.keep_warped) r.warped.clear();
  r.undistorted = std::move(undistorted);
  ctx.publishPreview(r.median, "median");
  ctx.setProgress(1.0, "done");
  return r;
}

}  // namespace fl::pipeline
