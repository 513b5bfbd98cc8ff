// engine/inpaint + pipeline::runCleanJob on synthetic facade sequences with ground truth
// (thesis ch. 4): quality against the true facade, timeline fill rate, Stage 2 locality,
// classifier errors, exemplar search speed/quality, determinism, cancellation, bad input.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <stop_token>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "engine/core/error.h"
#include "engine/core/image_metrics.h"
#include "engine/core/rng.h"
#include "engine/inpaint/appearance.h"
#include "engine/inpaint/spatial_inpaint.h"
#include "engine/inpaint/timeline_frames.h"
#include "engine/inpaint/likelihood_map.h"
#include "engine/inpaint/timeline_inpaint.h"
#include "engine/pipeline/clean_job.h"
#include "engine/synth/sequence.h"

namespace {

using namespace fl;

struct CleanRun {
  synth::SyntheticSequence seq;
  pipeline::CleanJobResult res;
  cv::Point2d shift;  // truth mosaic = result mosaic + shift
};

std::vector<cv::Mat> framesOf(const synth::SyntheticSequence& s) {
  std::vector<cv::Mat> f;
  for (const auto& fr : s.frames) f.push_back(fr.image);
  return f;
}

// Result image moved into truth mosaic coordinates (nearest neighbour, integer shift).
cv::Mat toTruth(const CleanRun& r, const cv::Mat& m, int interp = cv::INTER_NEAREST) {
  cv::Mat out;
  const cv::Matx23d T(1, 0, r.shift.x, 0, 1, r.shift.y);
  cv::warpAffine(m, out, T, r.seq.mosaic_size, interp, cv::BORDER_CONSTANT, cv::Scalar::all(-4));
  return out;
}


synth::SequenceOptions mainOptions() {
  synth::SequenceOptions o;  // 18 frames 360x240 like Building A
  o.occluders = 6;           // tree, van, sign, pole, tree, car: majority-occluded regions
  o.seed = 3;
  return o;
}

CleanRun runClean(const synth::SequenceOptions& so, pipeline::CleanJobOptions co) {
  CleanRun r;
  r.seq = synth::generateSequence(so);
  r.res = pipeline::runCleanJob(framesOf(r.seq), {}, co, JobContext());
  r.shift = r.seq.offset - r.res.mosaic.offset;
  return r;
}

const CleanRun& mainRun() {
  static const CleanRun run = [] {
    pipeline::CleanJobOptions co;
    co.compare_classifiers = true;
    CleanRun r = runClean(mainOptions(), co);
    std::printf("[clean 18x360x240] mosaic %.0f ms, motion %.0f ms, learning %.0f ms, stage 1 %.0f ms, "
                "stage 2 %.0f ms (search %.0f ms), total %.0f ms\n",
                r.res.mosaic_ms, r.res.motion_ms, r.res.learning_ms, r.res.stage1_ms,
                r.res.stage2_ms, r.res.stage2_search_ms, r.res.total_ms);
    std::printf("[clean] |Ω| %d, stage 1 %d, stage 2 %d, unfilled %d, training %d (+%d/-%d), "
                "shift (%.1f, %.1f)\n",
                r.res.omega_pixels, r.res.stage1_pixels, r.res.stage2_pixels, r.res.unfilled_pixels,
                r.res.training_patches, r.res.training_positives, r.res.training_negatives,
                r.shift.x, r.shift.y);
    for (const auto& e : r.res.classifier_errors)
      std::printf("[classifier] %s %d-fold error %.3f\n", e.name.c_str(), e.folds, e.error);
    return r;
  }();
  return run;
}

// The bar (§4.3): clean.png inside Ω at least 6 dB above the median mosaic and OpenCV Telea. Measured
// over the Ω pixels some frame saw unoccluded (truth occlusion_count >= 1), because the never-
// seen ones cap any method: on this sequence (seed 3, 6 occluders) 1547 of the 25207 Ω pixels
// are hidden behind the parked car and van in every frame; Stage 2 can only invent them
// (10.7 dB, median 10.0). Their 6 % of Ω at MSE ~5500 alone hold the PSNR of the whole of Ω
// below 10·log10(255² / (0.06·5500)) = 22.9 dB even with a perfect seen part, while the
// median's 18.16 dB + 6 = 24.2 dB. Measured (robust λ, border-shifted Stage 1 patches): seen part
// clean 27.31 dB vs median 20.11 (+7.2) and Telea 17.76 (+9.6); the whole of Ω 21.44 vs 18.16
// (+3.3) and Telea 17.76, asserted at +3. (Centred and half-shifted patches only: 27.73 / 21.70,
// but 5.5 % of Stage 2's pixels were seen ones.)
TEST(CleanJob, BeatsMedianAndTeleaInsideOmega) {
  const CleanRun& r = mainRun();
  const cv::Mat omega = toTruth(r, r.res.omega) & (r.seq.coverage > 0);
  const cv::Mat seen = omega & (r.seq.occlusion_count >= 1);
  ASSERT_GT(cv::countNonZero(seen), 500);
  const cv::Mat clean = toTruth(r, r.res.clean), median = toTruth(r, r.res.mosaic.median);
  cv::Mat telea;
  cv::inpaint(r.res.mosaic.median, r.res.omega, telea, 5, cv::INPAINT_TELEA);
  telea = toTruth(r, telea);
  const double pc = maskedPsnr(clean, r.seq.facade, seen), pm = maskedPsnr(median, r.seq.facade, seen),
               pt = maskedPsnr(telea, r.seq.facade, seen);
  const double ac = maskedPsnr(clean, r.seq.facade, omega), am = maskedPsnr(median, r.seq.facade, omega),
               at = maskedPsnr(telea, r.seq.facade, omega);
  std::printf("[psnr in Ω seen] clean %.2f dB, median %.2f dB, telea %.2f dB; whole Ω: clean %.2f, "
              "median %.2f, telea %.2f dB\n", pc, pm, pt, ac, am, at);
  EXPECT_GE(pc, pm + 6.0);
  EXPECT_GE(pc, pt + 6.0);
  EXPECT_GE(ac, am + 3.0);
  EXPECT_GE(ac, at + 3.0);
}

TEST(CleanJob, SeenPixelsComeFromTheTimeline) {
  const CleanRun& r = mainRun();
  cv::Mat src;
  cv::Mat s32;
  r.res.source_frame.convertTo(s32, CV_32F);
  src = toTruth(r, s32);
  const cv::Mat omega = toTruth(r, r.res.omega) & (r.seq.coverage > 0);
  const cv::Mat seen = omega & (r.seq.occlusion_count >= 1);
  const int n = cv::countNonZero(seen);
  ASSERT_GT(n, 100);
  const int fromTimeline = cv::countNonZero(seen & (src >= 0));
  const double rate = double(fromTimeline) / n;
  std::printf("[timeline fill] %d of %d seen Ω pixels from frames (%.1f%%)\n", fromTimeline, n, 100 * rate);
  EXPECT_GE(rate, 0.95);
}

// The Stage 1 step map (what the editor's replay animates) marks exactly the pixels Stage 1
// filled, numbered from 0 in CPT order; a step is never given to a Stage 2 or median pixel.
TEST(CleanJob, Stage1StepMarksExactlyTheStage1Pixels) {
  const CleanRun& r = mainRun();
  const cv::Mat& step = r.res.stage1_step;
  ASSERT_EQ(step.size(), r.res.source_frame.size());
  ASSERT_EQ(step.type(), CV_32S);
  const cv::Mat stepped = step >= 0;
  EXPECT_EQ(cv::countNonZero(stepped), r.res.stage1_pixels);
  EXPECT_EQ(cv::countNonZero(stepped & (r.res.source_frame < 0)), 0);
  double lo = 0, hi = 0;
  cv::minMaxLoc(step, &lo, &hi, nullptr, nullptr, stepped);
  EXPECT_EQ(lo, 0.0);
  EXPECT_GT(hi, 10.0);  // many patches, not one
}

// §4.3: Stage 2 touches only never-seen pixels plus a small margin: within the Stage 1 patch
// radius (5 px) of a pixel no frame saw (truth occlusion count 0). Measured (seed 3): 915 Stage 2
// pixels, 875 of them near never-seen ones (95.6 %). Before Stage 1 also tried patches with the
// pixel on their border (timeline_inpaint.cpp), it was 992 of 1050 (94.5 %): pixels seen in only
// 1-2 frames at the parked car's edge, where every centred view overlapped the car's moving edge.
TEST(CleanJob, StageTwoOnlyNearNeverSeenPixels) {
  const CleanRun& r = mainRun();
  cv::Mat s32;
  r.res.source_frame.convertTo(s32, CV_32F);
  const cv::Mat src = toTruth(r, s32);
  const cv::Mat spatial = src == float(inpaint::kSourceSpatial);
  const cv::Mat never = (r.seq.occlusion_count == 0) & (r.seq.coverage > 0);
  const cv::Mat box = cv::getStructuringElement(cv::MORPH_RECT, {11, 11});  // Stage 1 patch
  cv::Mat near;
  cv::dilate(never, near, box);
  const int n = cv::countNonZero(spatial);
  const int nearNever = cv::countNonZero(spatial & near);
  std::printf("[stage 2] %d pixels, %d within 5 px of never-seen pixels (%.1f %%; never-seen: %d)\n", n,
              nearNever, n ? 100.0 * nearNever / n : 100.0, cv::countNonZero(never));
  ASSERT_GT(n, 0);  // the car hides facade from every frame: Stage 2 has work
  EXPECT_GE(double(nearNever) / n, 0.95);
  EXPECT_EQ(r.res.unfilled_pixels, 0);
}

TEST(CleanJob, EveryOmegaPixelFilledAndCleanImprovesOnMedian) {
  const CleanRun& r = mainRun();
  EXPECT_EQ(r.res.unfilled_pixels, 0);
  EXPECT_EQ(r.res.stage1_pixels + r.res.stage2_pixels, r.res.omega_pixels);
  const cv::Mat omega = toTruth(r, r.res.omega) & (r.seq.coverage > 0);
  const double pc = maskedPsnr(toTruth(r, r.res.clean), r.seq.facade, omega);
  const double pm = maskedPsnr(toTruth(r, r.res.mosaic.median), r.seq.facade, omega);
  const cv::Mat seen = omega & (r.seq.occlusion_count >= 1), never = omega & (r.seq.occlusion_count == 0);
  const cv::Mat stage1 = toTruth(r, r.res.stage1);
  std::printf("[psnr] Ω seen (%d px): clean %.2f, median %.2f dB; Ω never seen (%d px): clean %.2f, "
              "median %.2f dB; stage 1 in Ω %.2f dB\n",
              cv::countNonZero(seen), maskedPsnr(toTruth(r, r.res.clean), r.seq.facade, seen),
              maskedPsnr(toTruth(r, r.res.mosaic.median), r.seq.facade, seen), cv::countNonZero(never),
              maskedPsnr(toTruth(r, r.res.clean), r.seq.facade, never),
              maskedPsnr(toTruth(r, r.res.mosaic.median), r.seq.facade, never),
              maskedPsnr(stage1, r.seq.facade, omega));
  EXPECT_GT(pc, pm + 1.0);
}

// The editor's test sequence (8 frames 240x160, 4 occluders) on several seeds: the last
// session saw seeds 3 and 11 not beat the median; with the robust λ of Stage 1 they do.
// Measured inside Ω: seed 3 clean 26.90 vs median 23.64 dB, seed 5 25.48 vs 20.33, seed 11
// 28.43 vs 23.17.
TEST(CleanJob, BeatsMedianOnSeveralSeeds) {
  for (const std::uint64_t seed : {3, 5, 11}) {
    synth::SequenceOptions so;
    so.frames = 8; so.width = 240; so.height = 160; so.occluders = 4; so.seed = seed;
    const CleanRun r = runClean(so, {});
    const cv::Mat omega = toTruth(r, r.res.omega) & (r.seq.coverage > 0);
    const double pc = maskedPsnr(toTruth(r, r.res.clean), r.seq.facade, omega);
    const double pm = maskedPsnr(toTruth(r, r.res.mosaic.median), r.seq.facade, omega);
    std::printf("[seed %d] psnr in Ω: clean %.2f dB, median %.2f dB\n", int(seed), pc, pm);
    EXPECT_GT(pc, pm + 2.0) << "seed " << seed;
  }
}

TEST(CleanJob, ClassifierErrorsReportedSvmBeatsKnn) {
  const CleanRun& r = mainRun();
  ASSERT_EQ(r.res.classifier_errors.size(), 4u);
  double fbKnn = 1, fbSvm = 1;
  for (const auto& e : r.res.classifier_errors) {
    EXPECT_GE(e.error, 0.0);
    EXPECT_LT(e.error, 0.5) << e.name;  // better than chance on a balanced set
    if (e.name == "fb-knn") fbKnn = e.error;
    if (e.name == "fb-svm") fbSvm = e.error;
  }
  EXPECT_LT(fbSvm, fbKnn);
  EXPECT_TRUE(std::isfinite(r.res.classifier_error));
}

// The timeline of a synthetic sequence warped by its true homographies (no registration error).
inpaint::TimelineFrames truthTimeline(const synth::SyntheticSequence& seq) {
  std::vector<mosaic::WarpedFrame> w;
  for (const auto& f : seq.frames) w.push_back(mosaic::warpFrame(f.image, f.to_mosaic, seq.mosaic_size));
  return inpaint::prepareTimeline(w, seq.mosaic_size, {}, JobContext());
}

TEST(CleanJob, MotionLikelihoodLowerOnOccluders) {
  // p^t_motion on the truth occluder pixels vs facade pixels of the same warped frames.
  synth::SequenceOptions so;
  so.frames = 8; so.width = 200; so.height = 140; so.occluders = 4; so.seed = 5;
  const auto seq = synth::generateSequence(so);
  const auto tf = truthTimeline(seq);
  double occ = 0, fac = 0;
  int no = 0, nf = 0;
  for (int t = 0; t < tf.frames(); ++t) {
    const auto om = mosaic::warpFrame(seq.frames[t].occluder_mask, seq.frames[t].to_mosaic, seq.mosaic_size);
    const cv::Mat occM = om.fullImage(seq.mosaic_size) > 127;
    occ += cv::sum(tf.pmotion[t].clone().setTo(0, ~occM | ~tf.valid[t]))[0];
    no += cv::countNonZero(occM & tf.valid[t]);
    fac += cv::sum(tf.pmotion[t].clone().setTo(0, occM | ~tf.valid[t]))[0];
    nf += cv::countNonZero(~occM & tf.valid[t]);
  }
  ASSERT_GT(no, 0);
  std::printf("[motion] mean p_motion occluders %.3f, facade %.3f\n", occ / no, fac / nf);
  EXPECT_LT(occ / no + 0.1, fac / nf);
}

TEST(CleanJob, EightBitTimelinesReadAsTheFloatsTheyReplaced) {
  // The timelines keep W_t as 8 bits (a quarter of the float images' memory) and recompute the
  // grey frames and F_t in each pass instead of holding them for all frames. The stages must
  // see exactly the values of the float timelines: patches, pixels and p_motion, bit for bit,
  // checked here against the float computation written out (§4.2.1).
  synth::SequenceOptions so;
  so.frames = 7; so.width = 160; so.height = 120; so.occluders = 3; so.seed = 9;
  const auto seq = synth::generateSequence(so);
  const auto tf = truthTimeline(seq);
  const int N = tf.frames();
  ASSERT_EQ(N, 7);
  std::vector<cv::Mat> f32(N), grey(N);
  for (int t = 0; t < N; ++t) {
    ASSERT_EQ(tf.image[t].type(), CV_8UC3);
    tf.image[t].convertTo(f32[t], CV_32FC3, 1.0 / 255.0);
    cv::cvtColor(f32[t], grey[t], cv::COLOR_BGR2GRAY);
  }
  const int P = tf.patch;
  std::vector<float> a(static_cast<std::size_t>(P * P * 3)), b(a.size());
  const cv::Point c = inpaint::clampCenter({tf.size.width / 2, tf.size.height / 3}, P, tf.size);
  for (int t = 0; t < N; ++t) {
    inpaint::rawPatch(tf.image[t], c, P, a.data());
    inpaint::rawPatch(f32[t], c, P, b.data());
    EXPECT_EQ(a, b) << "frame " << t;
    for (int y = 0; y < tf.size.height; y += 7)
      for (int x = 0; x < tf.size.width; x += 5)
        ASSERT_EQ(inpaint::unitPixel(tf.image[t], y, x), f32[t].at<cv::Vec3f>(y, x));
  }
  // F_t, mu and p_motion the float way, all frames held.
  std::vector<cv::Mat> F(N);
  double sum = 0.0, count = 0.0;
  for (int t = 0; t < N; ++t) {
    F[t] = cv::Mat::zeros(tf.size, CV_32F);
    for (int y = 0; y < tf.size.height; ++y)
      for (int x = 0; x < tf.size.width; ++x) {
        if (!tf.valid[t].at<uchar>(y, x)) continue;
        const bool hp = t > 0 && tf.valid[t - 1].at<uchar>(y, x);
        const bool hn = t + 1 < N && tf.valid[t + 1].at<uchar>(y, x);
        const float g = grey[t].at<float>(y, x);
        const float dp = hp ? std::abs(g - grey[t - 1].at<float>(y, x)) : 0.0f;
        const float dn = hn ? std::abs(grey[t + 1].at<float>(y, x) - g) : 0.0f;
        const float e = hp && hn ? dp * dn : hp ? dp * dp : hn ? dn * dn : 0.0f;
        F[t].at<float>(y, x) = e;
        sum += e;
        count += 1.0;
      }
  }
  EXPECT_NEAR(tf.mu, sum / count, 1e-12 * std::max(1.0, sum / count));
  for (int t = 0; t < N; ++t) {
    cv::Mat e, pm = cv::Mat::zeros(tf.size, CV_32F);
    cv::exp(F[t] * (-1.0 / std::max(tf.mu, 1e-9)), e);
    e.copyTo(pm, tf.valid[t]);
    EXPECT_EQ(cv::norm(pm, tf.pmotion[t], cv::NORM_INF), 0.0) << "frame " << t;
  }
  EXPECT_LT(inpaint::timelineBytes(12, {1000, 500}), 12.0 * 1000 * 500 * 22);
}

TEST(FilterBank, ThirtySevenDimsAndOrientedResponse) {
  inpaint::FilterBank fb(11);
  EXPECT_EQ(fb.dims(), 37);
  // A horizontal step edge: the strongest edge response comes from orientation 0 or its
  // opposite (filters 0 and 16 are the two scales' first orientation's edge filters).
  std::vector<float> raw(11 * 11 * 3), f(37);
  for (int y = 0; y < 11; ++y)
    for (int x = 0; x < 11; ++x)
      for (int k = 0; k < 3; ++k) raw[(y * 11 + x) * 3 + k] = y < 5 ? 0.2f : 0.8f;
  fb.features(raw.data(), f.data());
  int best = 0;
  for (int i = 0; i < 34; i += 2)
    if (std::abs(f[i]) > std::abs(f[best])) best = i;
  EXPECT_EQ(best % 16, 0) << "edge filter " << best;
  EXPECT_NEAR(f[35], 0.5f * (0.2f * 5 + 0.8f * 6) / 5.5f, 0.01);
}

TEST(StageTwo, FastSearchMatchesExhaustive) {
  // Holes: a block of the Stage 1 result in a textured area, filled twice.
  synth::SequenceOptions so;
  so.frames = 6; so.width = 200; so.height = 140; so.occluders = 0; so.seed = 7;
  const auto seq = synth::generateSequence(so);
  const auto tf = truthTimeline(seq);
  cv::Mat img32;
  seq.facade.convertTo(img32, CV_32FC3, 1.0 / 255.0);
  cv::Mat holes = cv::Mat::zeros(seq.mosaic_size, CV_8U);
  const cv::Point c(seq.mosaic_size.width / 2, seq.mosaic_size.height / 2);
  cv::rectangle(holes, cv::Rect(c.x - 12, c.y - 10, 24, 20), 255, cv::FILLED);
  cv::Mat source(seq.mosaic_size, CV_32S, cv::Scalar(inpaint::kSourceMedian));
  inpaint::Stage2Options o;
  o.max_frames = 0;  // search the given mosaic: the truth facade
  o.blend = false;
  o.search = inpaint::ExemplarSearch::Correlation;
  const auto corr = inpaint::spatialInpaint(tf, img32, source, holes, o, JobContext());
  o.search = inpaint::ExemplarSearch::CoarseToFine;
  const auto t0 = std::chrono::steady_clock::now();
  const auto fast = inpaint::spatialInpaint(tf, img32, source, holes, o, JobContext());
  const auto t1 = std::chrono::steady_clock::now();
  o.search = inpaint::ExemplarSearch::Exhaustive;
  const auto slow = inpaint::spatialInpaint(tf, img32, source, holes, o, JobContext());
  const auto t2 = std::chrono::steady_clock::now();
  const double pf = maskedPsnr(fast.image, seq.facade, holes), ps = maskedPsnr(slow.image, seq.facade, holes);
  const double ms_f = std::chrono::duration<double, std::milli>(t1 - t0).count();
  const double ms_s = std::chrono::duration<double, std::milli>(t2 - t1).count();
  std::printf("[stage 2 search] correlation (DFT) search %.1f ms %.2f dB\n", corr.search_ms,
              maskedPsnr(corr.image, seq.facade, holes));
  std::printf("[stage 2 search] coarse-to-fine %.1f ms (search %.1f) %.2f dB, exhaustive %.1f ms (search %.1f) "
              "%.2f dB, speed ratio %.1fx\n",
              ms_f, fast.search_ms, pf, ms_s, slow.search_ms, ps, slow.search_ms / std::max(1e-3, fast.search_ms));
  std::printf("[stage 2 search] CPU: coarse-to-fine %.1f ms, exhaustive %.1f ms\n", fast.search_cpu_ms,
              slow.search_cpu_ms);
  EXPECT_EQ(fast.filled_pixels, cv::countNonZero(holes));
  EXPECT_EQ(slow.filled_pixels, cv::countNonZero(holes));
  EXPECT_NEAR(pf, ps, 0.5);
}

// The quality bound on the accelerated search, in the clean job itself: the same
// cached Stage 1 result (18x360x240, seed 3) re-run from Stage 2 with the coarse-to-fine and
// the plain exhaustive search over the same centres; PSNR against the truth facade on the
// Stage 2 pixels and on the whole Ω within 0.5 dB. (The speed is measured by
// `facadelab-cli bench stage2`, not asserted.) Measured: 13.76 / 21.08 dB for both.
TEST(StageTwo, CoarseToFineWithinHalfDbOfExhaustiveInTheCleanJob) {
  const synth::SequenceOptions so = mainOptions();
  CleanRun base;
  base.seq = synth::generateSequence(so);
  pipeline::CleanJobOptions co;
  co.likelihood_maps = false;
  co.keep_cache = true;
  base.res = pipeline::runCleanJob(framesOf(base.seq), {}, co, JobContext());
  base.shift = base.seq.offset - base.res.mosaic.offset;
  const pipeline::CleanRerun rerun{pipeline::CleanStage::Stage2, base.res.cache};
  auto stage2 = [&](const std::string& search) {
    pipeline::CleanJobOptions o = co;
    o.stage2_search = search;
    CleanRun r = base;
    r.res = pipeline::runCleanJob(framesOf(base.seq), {}, o, JobContext(), rerun);
    return r;
  };
  const CleanRun fast = stage2("coarse-to-fine"), slow = stage2("exhaustive");
  ASSERT_EQ(fast.res.stage2_pixels, slow.res.stage2_pixels);
  ASSERT_GT(fast.res.stage2_pixels, 100);
  const cv::Mat st2 = toTruth(fast, fast.res.source_frame) == inpaint::kSourceSpatial;
  const cv::Mat omega = toTruth(fast, fast.res.omega) != 0;
  const double f2 = maskedPsnr(toTruth(fast, fast.res.clean), fast.seq.facade, st2);
  const double s2 = maskedPsnr(toTruth(slow, slow.res.clean), slow.seq.facade, st2);
  const double fo = maskedPsnr(toTruth(fast, fast.res.clean), fast.seq.facade, omega);
  const double sO = maskedPsnr(toTruth(slow, slow.res.clean), slow.seq.facade, omega);
  std::printf("[stage 2 in clean] %d px: coarse-to-fine %.2f dB (Ω %.2f), exhaustive %.2f dB (Ω %.2f); "
              "search %.1f vs %.1f ms CPU\n",
              fast.res.stage2_pixels, f2, fo, s2, sO, fast.res.stage2_search_cpu_ms,
              slow.res.stage2_search_cpu_ms);
  EXPECT_NEAR(f2, s2, 0.5);
  EXPECT_NEAR(fo, sO, 0.5);
}

TEST(CleanJob, DeterministicForSeed) {
  synth::SequenceOptions so;
  so.frames = 7; so.width = 200; so.height = 140; so.occluders = 4; so.seed = 11;
  pipeline::CleanJobOptions co;
  co.seed = 4;
  const CleanRun a = runClean(so, co), b = runClean(so, co);
  EXPECT_EQ(cv::norm(a.res.clean, b.res.clean, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.res.source_frame, b.res.source_frame, cv::NORM_INF), 0.0);
  EXPECT_EQ(a.res.classifier_error, b.res.classifier_error);
}

TEST(CleanJob, CancelStops) {
  synth::SequenceOptions so;
  so.frames = 7; so.width = 200; so.height = 140; so.occluders = 4; so.seed = 11;
  const auto seq = synth::generateSequence(so);
  std::stop_source stop;
  JobSinks sinks;
  bool sawStage1 = false;
  sinks.progress = [&](double, const std::string& stage) {
    if (stage == "stage 1" || stage == "learning") { sawStage1 = true; stop.request_stop(); }
  };
  JobContext ctx(sinks, stop.get_token());
  EXPECT_THROW(pipeline::runCleanJob(framesOf(seq), {}, {}, ctx), Cancelled);
  EXPECT_TRUE(sawStage1);
}

TEST(CleanJob, BadInputsGiveClearErrors) {
  synth::SequenceOptions so;
  so.frames = 4; so.width = 160; so.height = 120; so.seed = 2;
  const auto seq = synth::generateSequence(so);
  auto frames = framesOf(seq);
  std::vector<cv::Mat> two(frames.begin(), frames.begin() + 2);
  std::vector<cv::Mat> one(frames.begin(), frames.begin() + 1);
  EXPECT_THROW(pipeline::runCleanJob(two, {}, {}, JobContext()), InputError);
  EXPECT_THROW(pipeline::runCleanJob(one, {}, {}, JobContext()), InputError);
  std::vector<cv::Mat> blank(5, cv::Mat(120, 160, CV_8UC3, cv::Scalar(128, 128, 128)));
  try {
    pipeline::runCleanJob(blank, {}, {}, JobContext());
    ADD_FAILURE() << "a featureless wall must not give a result";
  } catch (const InputError& e) {
    std::printf("[featureless] %s\n", e.what());
  }
  pipeline::CleanJobOptions bad;
  bad.appearance = "svm-fb";
  EXPECT_THROW(bad.Check(), OptionError);
  bad = {};
  bad.patch = 10;
  EXPECT_THROW(bad.Check(), OptionError);
  pipeline::CleanJobOptions edit;
  edit.mask_edit = cv::Mat::zeros(10, 10, CV_8U);
  EXPECT_THROW(pipeline::runCleanJob(frames, {}, edit, JobContext()), InputError);
}

// §4.3 τ_app: the Gaussian colour models separate building grey from leaf green.
TEST(ColourGate, GaussianColourModelsSeparateBuildingFromLeaves) {
  inpaint::TrainingSet set;
  Rng rng(5);
  const int px = 25;  // pixels per patch row
  set.raw.create(200, px * 3, CV_32F);
  for (int i = 0; i < 200; ++i) {
    const bool building = i < 100;
    set.labels.push_back(building ? 1 : 0);
    float* row = set.raw.ptr<float>(i);
    for (int k = 0; k < px; ++k) {
      // Building: grey plaster around 0.6 (BGR equal); foreground: green leaves (B .2 G .5 R .2).
      const double g = rng.uniform(-0.08, 0.08);
      const cv::Vec3d c = building ? cv::Vec3d(0.6, 0.6, 0.6) + cv::Vec3d(g, g, g)
                                   : cv::Vec3d(0.2 + rng.uniform(-0.05, 0.05), 0.5 + g,
                                               0.2 + rng.uniform(-0.05, 0.05));
      for (int ch = 0; ch < 3; ++ch) row[k * 3 + ch] = static_cast<float>(c[ch]);
    }
  }
  const inpaint::ColourModel m = inpaint::fitColourModel(set);
  ASSERT_TRUE(m.valid);
  EXPECT_GT(m.building({0.62f, 0.6f, 0.58f}), 0.95);
  EXPECT_LT(m.building({0.2f, 0.52f, 0.21f}), 0.05);
  EXPECT_NEAR(m.mean_building[1], 0.6, 0.02);
  EXPECT_NEAR(m.mean_foreground[1], 0.5, 0.02);
  inpaint::TrainingSet empty;
  EXPECT_FALSE(inpaint::fitColourModel(empty).valid);
  EXPECT_EQ(inpaint::fitColourModel(empty).building({0.2f, 0.5f, 0.2f}), 1.0);
  inpaint::Stage1Options o;
  o.tau_app = 1.0;
  EXPECT_THROW(o.Check(), OptionError);
}

// On the main sequence: the labelling finds occlusion-junction negatives (§4.2.3), and at
// least half of them touch a truth occluder in the frame they were taken from (the rest are
// building patches next to a moving edge: label noise the classifier must absorb, §4.2.3).
TEST(CleanJob, ColourGateAndJunctionNegatives) {
  const CleanRun& r = mainRun();
  std::printf("[τ_app] %d pixels gated in Stage 1; %d junction negatives of %d negatives\n",
              r.res.stage1_app_gated, r.res.training_junctions, r.res.training_negatives);
  EXPECT_GT(r.res.training_junctions, 0);
  // Junction negatives, checked against the truth occluder masks (frames as labelled).
  synth::SyntheticSequence s = r.seq;
  const auto tf = truthTimeline(s);
  std::vector<geometry::Homography> H;
  for (const auto& f : s.frames) H.push_back(f.to_mosaic);
  cv::Mat omega = toTruth(r, r.res.omega);
  const auto set = inpaint::automaticLabels(tf, framesOf(s), H, s.facade, omega, {}, JobContext());
  ASSERT_GT(set.negatives_junctions, 0);
  int straddle = 0, fg = 0;
  for (std::size_t i = 0; i < set.junction_centers.size(); ++i) {
    const int t = set.junction_frames[i];
    const auto om = mosaic::warpFrame(s.frames[t].occluder_mask, s.frames[t].to_mosaic, s.mosaic_size);
    const cv::Mat occ = om.fullImage(s.mosaic_size) > 127;
    const cv::Point c = set.junction_centers[i];
    const int n = cv::countNonZero(occ(cv::Rect(c.x - 5, c.y - 5, 11, 11)));
    straddle += n > 0 && n < 121;
    fg += n > 0;
  }
  const double rs = double(straddle) / set.junction_centers.size();
  const double rf = double(fg) / set.junction_centers.size();
  std::printf("[junctions] %zu junction negatives: %.1f%% straddle a truth occluder contour, "
              "%.1f%% touch an occluder\n", set.junction_centers.size(), 100 * rs, 100 * rf);
  EXPECT_GE(rf, 0.5);
}


// §4.2 / Fig. 4.11: the likelihood maps are the exact argmax_t B of Stage 1's criterion (checked
// by brute force over every view at sampled centres), B = p_motion · p_app, and B separates
// what the timeline shows of the facade from the pixels no frame saw.
TEST(LikelihoodMaps, ExactArgmaxAndHighOnSeenFacade) {
  synth::SequenceOptions so;
  so.frames = 8; so.width = 240; so.height = 160; so.occluders = 4; so.seed = 5;
  const auto seq = synth::generateSequence(so);
  pipeline::CleanJobOptions co;
  // The default FB+SVM (§4.2.3). Measured on this sequence, mean B on the always seen facade /
  // the never seen pixels: fb-svm 0.80 / 0.21, pca-knn 0.80 / 0.48, fb-knn 0.76 / 0.61 (the
  // KNN vote calls much of the car "building"; SVM is the better classifier, as in the thesis).
  co.appearance = "fb-svm";
  co.keep_cache = true;
  const auto res = pipeline::runCleanJob(framesOf(seq), {}, co, JobContext());
  ASSERT_TRUE(res.cache);
  const auto& L = res.likelihood;
  ASSERT_FALSE(L.empty());
  ASSERT_EQ(L.building.size(), res.mosaic.mosaic_size);
  const auto& tf = res.cache->tf;
  const auto& app = *res.cache->appearance;
  std::vector<float> raw(static_cast<std::size_t>(tf.patch * tf.patch * 3));
  int checked = 0;
  for (int y = L.stride / 2; y < tf.size.height; y += 7 * L.stride)
    for (int x = L.stride / 2; x < tf.size.width; x += 7 * L.stride) {
      const float b = L.building.at<float>(y, x);
      if (b < 0) continue;
      // The grid cell's centre patch, as the map evaluated it.
      const int x0 = x / L.stride * L.stride, y0 = y / L.stride * L.stride;
      const cv::Rect cell = cv::Rect(x0, y0, L.stride, L.stride) & cv::Rect(0, 0, tf.size.width, tf.size.height);
      const cv::Point c = inpaint::clampCenter({cell.x + cell.width / 2, cell.y + cell.height / 2}, tf.patch, tf.size);
      double best = -1, bestApp = -1, bestMotion = -1;
      for (int t = 0; t < tf.frames(); ++t) {
        if (!tf.patch_valid[t].at<uchar>(c)) continue;
        inpaint::rawPatch(tf.image[t], c, tf.patch, raw.data());
        const double pm = tf.patch_motion[t].at<float>(c), pa = app.likelihood(raw.data(), c);
        if (pm * pa > best) { best = pm * pa; bestApp = pa; bestMotion = pm; }
      }
      ASSERT_GE(best, 0.0);
      EXPECT_NEAR(b, best, 1e-4) << "at " << x << "," << y;
      EXPECT_NEAR(L.app.at<float>(y, x) * L.motion.at<float>(y, x), b, 1e-4);
      (void)bestApp;
      (void)bestMotion;
      ++checked;
    }
  EXPECT_GT(checked, 50);
  // Truth: B on the facade every frame saw vs the pixels no frame saw.
  cv::Mat Bt;
  const cv::Point2d shift = seq.offset - res.mosaic.offset;
  cv::warpAffine(L.building, Bt, cv::Matx23d(1, 0, shift.x, 0, 1, shift.y), seq.mosaic_size,
                 cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar::all(-1));
  const cv::Mat valid = Bt >= 0;
  const cv::Mat always = (seq.occlusion_count == seq.coverage) & (seq.coverage > 0) & valid;
  const cv::Mat never = (seq.occlusion_count == 0) & (seq.coverage > 0) & valid;
  ASSERT_GT(cv::countNonZero(always), 1000);
  ASSERT_GT(cv::countNonZero(never), 50);
  const double ba = cv::mean(Bt, always)[0], bn = cv::mean(Bt, never)[0];
  auto inTruth = [&](const cv::Mat& m) {
    cv::Mat o;
    cv::warpAffine(m, o, cv::Matx23d(1, 0, shift.x, 0, 1, shift.y), seq.mosaic_size, cv::INTER_NEAREST,
                   cv::BORDER_CONSTANT, cv::Scalar::all(-1));
    return o;
  };
  const cv::Mat At = inTruth(L.app), Mt = inTruth(L.motion);
  std::printf("[likelihood maps] %s: stride %d, %d centres, %d evaluations; mean B: always seen %.3f, "
              "never seen %.3f; p_app %.3f / %.3f; p_motion %.3f / %.3f\n", co.appearance.c_str(), L.stride,
              L.centres, L.evaluations, ba, bn, cv::mean(At, always)[0], cv::mean(At, never)[0],
              cv::mean(Mt, always)[0], cv::mean(Mt, never)[0]);
  EXPECT_GT(ba, 0.6);
  EXPECT_GT(ba, bn + 0.3);
  EXPECT_GT(cv::mean(At, always)[0], cv::mean(At, never)[0] + 0.3);
}

namespace {
pipeline::CleanJobOptions rerunOptions() {
  pipeline::CleanJobOptions co;
  co.appearance = "fb-knn";
  co.keep_cache = true;
  return co;
}
synth::SequenceOptions rerunSequence() {
  synth::SequenceOptions so;
  so.frames = 8; so.width = 240; so.height = 160; so.occluders = 4; so.seed = 5;
  return so;
}
// A painted disc of Ω on facade pixels outside the MAD Ω that every frame sees.
cv::Mat paintedDisc(const pipeline::CleanJobResult& r, const synth::SyntheticSequence& seq, cv::Mat& disc) {
  const cv::Point2d shift = r.mosaic.offset - seq.offset;  // truth -> result
  cv::Mat always;
  cv::warpAffine((seq.occlusion_count == seq.coverage) & (seq.coverage > 0), always,
                 cv::Matx23d(1, 0, shift.x, 0, 1, shift.y), r.mosaic.mosaic_size, cv::INTER_NEAREST);
  cv::Mat freeArea = always & (r.omega == 0);
  cv::erode(freeArea, freeArea, cv::getStructuringElement(cv::MORPH_ELLIPSE, {31, 31}));
  std::vector<cv::Point> pts;
  cv::findNonZero(freeArea, pts);
  disc = cv::Mat::zeros(r.mosaic.mosaic_size, CV_8U);
  if (pts.empty()) return {};
  cv::circle(disc, pts[pts.size() / 2], 8, cv::Scalar(255), cv::FILLED);
  return r.omega | disc;
}
}  // namespace

// The editor's "re-run from": later stages reuse the cache, the painted Ω is held fixed. A
// re-run from the mask equals a full run with the same painted Ω (the cache is faithful); a
// re-run from Stage 1 keeps the registration and likelihood and fills the painted pixels from
// the timeline.
TEST(CleanRerun, FromStage1KeepsPaintedOmegaAndRegistration) {
  const auto seq = synth::generateSequence(rerunSequence());
  const auto frames = framesOf(seq);
  const auto r1 = pipeline::runCleanJob(frames, {}, rerunOptions(), JobContext());
  ASSERT_TRUE(r1.cache);
  cv::Mat disc;
  pipeline::CleanJobOptions co = rerunOptions();
  co.mask_edit = paintedDisc(r1, seq, disc);
  ASSERT_FALSE(co.mask_edit.empty());
  const int painted = cv::countNonZero(disc);
  ASSERT_GT(painted, 150);
  ASSERT_EQ(cv::countNonZero(disc & r1.omega), 0);

  const auto r2 = pipeline::runCleanJob(frames, {}, co, JobContext(), {pipeline::CleanStage::Stage1, r1.cache});
  EXPECT_EQ(r2.started_from, pipeline::CleanStage::Stage1);
  EXPECT_EQ(r2.reused, "registration, median/MAD/Ω, building likelihood");
  EXPECT_EQ(r2.mosaic_ms, 0.0);
  EXPECT_EQ(r2.learning_ms, 0.0);
  ASSERT_EQ(r2.mosaic.frames.size(), r1.mosaic.frames.size());
  for (std::size_t t = 0; t < r1.mosaic.frames.size(); ++t)
    EXPECT_EQ(cv::norm(cv::Mat(r1.mosaic.frames[t].to_mosaic), cv::Mat(r2.mosaic.frames[t].to_mosaic)), 0.0);
  EXPECT_EQ(cv::countNonZero(disc & ~r2.omega), 0);  // the painted pixels stay in Ω
  const cv::Mat fromFrames = disc & (r2.source_frame >= 0);
  const cv::Mat median = disc & (r2.source_frame == inpaint::kSourceMedian);
  std::printf("[rerun stage 1] painted %d px: %d from the timeline, %d left as median; |Ω| %d -> %d; "
              "full run %.0f ms, re-run from Stage 1 %.0f ms (wall)\n",
              painted, cv::countNonZero(fromFrames), cv::countNonZero(median), r1.omega_pixels, r2.omega_pixels,
              r1.total_ms, r2.total_ms);
  EXPECT_EQ(cv::countNonZero(median), 0);
  EXPECT_GE(cv::countNonZero(fromFrames), painted * 9 / 10);  // seen by every frame
  EXPECT_EQ(cv::countNonZero(r2.source_frame == inpaint::kSourceUnfilled), 0);

  // From the mask: same as a full run with the painted Ω.
  const auto full = pipeline::runCleanJob(frames, {}, co, JobContext());
  const auto fromMask = pipeline::runCleanJob(frames, {}, co, JobContext(), {pipeline::CleanStage::Mask, r1.cache});
  EXPECT_EQ(fromMask.reused, "registration");
  EXPECT_EQ(cv::norm(full.clean, fromMask.clean, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(full.mosaic.mad, fromMask.mosaic.mad, cv::NORM_INF), 0.0);
  EXPECT_EQ(full.stage1_pixels, fromMask.stage1_pixels);

  // From Stage 2: the cached Stage 1 is kept, the newly painted pixels are Stage 2 holes.
  const auto s2 = pipeline::runCleanJob(frames, {}, co, JobContext(), {pipeline::CleanStage::Stage2, r1.cache});
  EXPECT_EQ(s2.reused, "registration, median/MAD/Ω, building likelihood, Stage 1");
  EXPECT_EQ(cv::countNonZero(disc & (s2.source_frame != inpaint::kSourceSpatial)), 0);
  const cv::Mat keptStage1 = (r1.source_frame >= 0);
  EXPECT_EQ(cv::countNonZero(keptStage1 & (s2.source_frame != r1.source_frame)), 0);
}

TEST(CleanRerun, MismatchedCacheIsAClearError) {
  const auto seq = synth::generateSequence(rerunSequence());
  auto frames = framesOf(seq);
  const auto r1 = pipeline::runCleanJob(frames, {}, rerunOptions(), JobContext());
  auto expectError = [&](const std::vector<cv::Mat>& f, const pipeline::CleanJobOptions& o,
                         pipeline::CleanStage from, const std::string& says) {
    try {
      (void)pipeline::runCleanJob(f, {}, o, JobContext(), {from, r1.cache});
      ADD_FAILURE() << "no error for " << says;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  auto fewer = frames;
  fewer.pop_back();
  expectError(fewer, rerunOptions(), pipeline::CleanStage::Stage1, "re-run from registration");
  auto changed = frames;
  changed[3] = frames[3].clone();
  changed[3].at<cv::Vec3b>(10, 10) += cv::Vec3b(9, 9, 9);
  expectError(changed, rerunOptions(), pipeline::CleanStage::Stage2, "pixels of frame 3 changed");
  pipeline::CleanJobOptions o = rerunOptions();
  o.T_motion = 0.7;
  expectError(frames, o, pipeline::CleanStage::Stage2, "re-run from stage1");
  o = rerunOptions();
  o.appearance = "fb-svm";
  expectError(frames, o, pipeline::CleanStage::Stage1, "re-run from mask");
  try {
    (void)pipeline::runCleanJob(frames, {}, rerunOptions(), JobContext(), {pipeline::CleanStage::Stage1, nullptr});
    ADD_FAILURE() << "no error without a cache";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no earlier run"), std::string::npos) << e.what();
  }
  // A changed Stage 2 option is what a re-run from Stage 2 is for.
  o = rerunOptions();
  o.stage2_patch = 15;
  EXPECT_NO_THROW((void)pipeline::runCleanJob(frames, {}, o, JobContext(), {pipeline::CleanStage::Stage2, r1.cache}));
}

}  // namespace
