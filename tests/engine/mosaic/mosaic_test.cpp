// engine/mosaic + pipeline::runMosaicJob on synthetic sequences with ground truth (§4.1).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stop_token>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/geometry/rectify.h"
#include "engine/mosaic/bundle_adjust.h"
#include "engine/mosaic/lens.h"
#include "engine/mosaic/pollution.h"
#include "engine/mosaic/registration.h"
#include "engine/mosaic/timeline.h"
#include "engine/mosaic/warp.h"
#include "engine/pipeline/mosaic_job.h"
#include "engine/synth/sequence.h"
#include "tests/engine/mosaic/sequence_frames.h"

namespace {

using namespace fl;

// ---------------------------------------------------------------- timeline statistics

TEST(Timeline, OddCountMedianAndMad) {
  // Channel 0: {10, 20, 30} -> median 20, |dev| {10, 0, 10} -> MAD 10.
  // Channel 1: {5, 5, 200} -> median 5 (one outlier ignored), MAD 0.
  // Channel 2: {0, 100, 255} -> median 100, |dev| {100, 0, 155} -> MAD 100.
  const auto s = mosaic::timelineStats({{10, 5, 0}, {20, 5, 100}, {30, 200, 255}});
  EXPECT_EQ(s.count, 3);
  EXPECT_FLOAT_EQ(s.median[0], 20.0f);
  EXPECT_FLOAT_EQ(s.median[1], 5.0f);
  EXPECT_FLOAT_EQ(s.median[2], 100.0f);
  EXPECT_FLOAT_EQ(s.mad[0], 10.0f);
  EXPECT_FLOAT_EQ(s.mad[1], 0.0f);
  EXPECT_FLOAT_EQ(s.mad[2], 100.0f);
  EXPECT_FLOAT_EQ(s.mad_sum, 110.0f);  // summed over channels (§4.1.2)
}

TEST(Timeline, EvenCountUsesMeanOfMiddleValues) {
  // {10, 20, 30, 100} -> median 25; |dev| {15, 5, 5, 75} -> MAD (5 + 15) / 2 = 10.
  const auto s = mosaic::timelineStats({{10, 10, 10}, {30, 30, 30}, {100, 100, 100}, {20, 20, 20}});
  EXPECT_EQ(s.count, 4);
  EXPECT_FLOAT_EQ(s.median[0], 25.0f);
  EXPECT_FLOAT_EQ(s.mad[0], 10.0f);
  EXPECT_FLOAT_EQ(s.mad_sum, 30.0f);
  // Two values: the mean, MAD = half the spread.
  const auto two = mosaic::timelineStats({{0, 50, 100}, {10, 50, 0}});
  EXPECT_FLOAT_EQ(two.median[0], 5.0f);
  EXPECT_FLOAT_EQ(two.median[2], 50.0f);
  EXPECT_FLOAT_EQ(two.mad_sum, 5.0f + 0.0f + 50.0f);
}

TEST(Timeline, SingleAndEmptyTimelines) {
  const auto one = mosaic::timelineStats({{7, 8, 9}});
  EXPECT_EQ(one.count, 1);
  EXPECT_FLOAT_EQ(one.median[2], 9.0f);
  EXPECT_FLOAT_EQ(one.mad_sum, 0.0f);
  const auto none = mosaic::timelineStats(std::vector<cv::Vec3b>{});
  EXPECT_EQ(none.count, 0);
  EXPECT_FLOAT_EQ(none.mad_sum, 0.0f);
}

TEST(Timeline, MedianInPlaceMatchesSorting) {
  Rng rng(5);
  for (int n = 1; n <= 40; ++n) {
    std::vector<float> v(n);
    for (auto& x : v) x = static_cast<float>(rng.uniformInt(0, 255));
    std::vector<float> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    const float expect = n % 2 ? sorted[n / 2] : 0.5f * (sorted[n / 2 - 1] + sorted[n / 2]);
    EXPECT_FLOAT_EQ(mosaic::medianInPlace(v.data(), n), expect) << "n = " << n;
  }
}

TEST(Timeline, MosaicOfHandMadeFramesIncludingUncoveredPixels) {
  // Three 4x1 "warped frames" over a 6x1 mosaic: pixel 0 seen by none, pixel 5 by none.
  std::vector<mosaic::WarpedFrame> frames(3);
  const unsigned char vals[3][4] = {{10, 20, 30, 40}, {12, 22, 200, 42}, {11, 90, 31, 44}};
  for (int f = 0; f < 3; ++f) {
    frames[f].roi = cv::Rect(1, 0, 4, 1);
    frames[f].image = cv::Mat(1, 4, CV_8UC3);
    for (int x = 0; x < 4; ++x) frames[f].image.at<cv::Vec3b>(0, x) = cv::Vec3b::all(vals[f][x]);
    frames[f].mask = cv::Mat(1, 4, CV_8U, cv::Scalar(255));
  }
  frames[2].mask.at<unsigned char>(0, 3) = 0;  // frame 2 does not see mosaic x = 4
  const auto mm = mosaic::medianMadMosaic(frames, {6, 1}, JobContext());
  EXPECT_EQ(mm.coverage.at<unsigned char>(0, 0), 0);
  EXPECT_EQ(mm.coverage.at<unsigned char>(0, 1), 3);
  EXPECT_EQ(mm.coverage.at<unsigned char>(0, 4), 2);
  EXPECT_EQ(mm.coverage.at<unsigned char>(0, 5), 0);
  EXPECT_EQ(mm.median.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(mm.median.at<cv::Vec3b>(0, 1), cv::Vec3b::all(11));
  EXPECT_EQ(mm.median.at<cv::Vec3b>(0, 2), cv::Vec3b::all(22));  // 90 is an outlier
  EXPECT_EQ(mm.median.at<cv::Vec3b>(0, 3), cv::Vec3b::all(31));
  EXPECT_EQ(mm.median.at<cv::Vec3b>(0, 4), cv::Vec3b::all(41));  // (40 + 42) / 2
  EXPECT_FLOAT_EQ(mm.mad.at<float>(0, 1), 3.0f);                 // 1 per channel
  EXPECT_FLOAT_EQ(mm.mad.at<float>(0, 2), 6.0f);                 // |dev| {2,0,68} -> 2
  EXPECT_FLOAT_EQ(mm.mad.at<float>(0, 4), 3.0f);                 // |dev| {1,1} -> 1
  EXPECT_FLOAT_EQ(mm.mad.at<float>(0, 0), 0.0f);
}

// ---------------------------------------------------------------- polluted region

TEST(Pollution, MajorityFilterRemovesSpecksAndFillsHoles) {
  cv::Mat m(20, 20, CV_8U, cv::Scalar(0));
  m(cv::Rect(4, 4, 10, 10)).setTo(255);
  m.at<unsigned char>(8, 8) = 0;    // a hole inside the block
  m.at<unsigned char>(17, 2) = 255;  // an isolated speck
  const cv::Mat f = mosaic::majorityFilter(m, 5);
  EXPECT_EQ(f.at<unsigned char>(8, 8), 255);
  EXPECT_EQ(f.at<unsigned char>(17, 2), 0);
  EXPECT_EQ(f.at<unsigned char>(9, 9), 255);
  EXPECT_EQ(f.at<unsigned char>(0, 0), 0);
}

TEST(Pollution, MeanAndX84Thresholds) {
  // MADs {1, 1, 1, 1, 2, 2, 2, 100} on covered pixels, plus one uncovered pixel (ignored).
  cv::Mat mad = (cv::Mat_<float>(1, 9) << 1, 1, 1, 1, 2, 2, 2, 100, 1000);
  cv::Mat cov = (cv::Mat_<unsigned char>(1, 9) << 3, 3, 3, 3, 3, 3, 3, 3, 0);
  mosaic::PollutionOptions o;
  EXPECT_NEAR(mosaic::madThreshold(mad, cov, o), 110.0 / 8.0, 1e-9);
  o.threshold = mosaic::MadThreshold::X84;
  // median (upper middle of 8) = 2; |MAD - 2| = {1,1,1,1,0,0,0,98} -> median 1; 2 + 5.2 * 1.
  EXPECT_NEAR(mosaic::madThreshold(mad, cov, o), 7.2, 1e-5);
  o.majority_size = 4;
  EXPECT_THROW(o.Check(), OptionError);
}

// ---------------------------------------------------------------- synthetic sequences

struct Truth {
  synth::SyntheticSequence seq;
  pipeline::MosaicJobResult result;
  double seconds = 0.0;
};

using fl::test::framesOf;
using fl::test::namesOf;

// The Building-A-sized sequence (18 frames 360x240), generated and mosaicked once.
const Truth& buildingA() {
  static const Truth t = [] {
    Truth r;
    synth::SequenceOptions so;
    so.seed = 7;
    r.seq = synth::generateSequence(so);
    const auto t0 = std::chrono::steady_clock::now();
    r.result = pipeline::runMosaicJob(framesOf(r.seq), namesOf(r.seq), {}, JobContext());
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  }();
  return t;
}

// Frame -> reference-frame homography from a frame -> mosaic one and its mosaic offset.
geometry::Homography toReference(const geometry::Homography& to_mosaic, cv::Point2d offset) {
  return geometry::translation(-offset.x, -offset.y) * to_mosaic;
}

// Registration error of frame t where it matters for the mosaic: at a grid of frame pixels
// that see the facade (truth occluder mask 0), distance between our and the true position.
double visibleError(const geometry::Homography& ours, const synth::SequenceFrame& truth,
                    cv::Point2d ourOffset, cv::Point2d truthOffset) {
  const geometry::Homography a = geometry::translation(-ourOffset.x, -ourOffset.y) * ours;
  const geometry::Homography b = geometry::translation(-truthOffset.x, -truthOffset.y) * truth.to_mosaic;
  double worst = 0.0;
  for (int y = 4; y < truth.image.rows - 4; y += 8)
    for (int x = 4; x < truth.image.cols - 4; x += 8) {
      if (truth.occluder_mask.at<unsigned char>(y, x)) continue;
      const cv::Point2d pa = geometry::mapPoint(a, {double(x), double(y)});
      const cv::Point2d pb = geometry::mapPoint(b, {double(x), double(y)});
      worst = std::max(worst, std::hypot(pa.x - pb.x, pa.y - pb.y));
    }
  return worst;
}

void checkHomographiesAgreeWithTruthUpToTheOffset() {
  const Truth& t = buildingA();
  ASSERT_EQ(t.result.frames.size(), t.seq.frames.size());
  EXPECT_EQ(t.result.reference, t.seq.reference);
  EXPECT_EQ(t.result.reference, 8);  // ceil(18/2) - 1
  const cv::Size fs = t.seq.frames[0].image.size();
  double worst = 0.0, sum = 0.0, worstVisible = 0.0, sumRefined = 0.0;
  for (std::size_t i = 0; i < t.seq.frames.size(); ++i) {
    const double d =
        geometry::cornerDistance(toReference(t.result.frames[i].to_mosaic, t.result.offset),
                             toReference(t.seq.frames[i].to_mosaic, t.seq.offset), fs);
    const double v =
        visibleError(t.result.frames[i].to_mosaic, t.seq.frames[i], t.result.offset, t.seq.offset);
    worst = std::max(worst, d);
    worstVisible = std::max(worstVisible, v);
    sum += d;
    sumRefined += geometry::cornerDistance(toReference(t.result.frames[i].to_mosaic_refined, t.result.offset),
                                       toReference(t.seq.frames[i].to_mosaic, t.seq.offset), fs);
    // Measured after BA: worst frame 1.04 px (frame 0, the far end; 1.60 px before BA).
    EXPECT_LT(d, 1.25) << "frame " << i;
    EXPECT_LT(v, 1.25) << "frame " << i;
    std::printf("%s%.2f", i ? " " : "[ registration ] corner error per frame (px): ", d);
  }
  const double mean = sum / static_cast<double>(t.seq.frames.size());
  const double meanRefined = sumRefined / static_cast<double>(t.seq.frames.size());
  const auto& r = t.result;
  std::printf("\n[ registration ] vs truth: corner error mean %.3f px (before BA %.3f px), worst "
              "%.3f px; worst on visible facade %.3f px; pair RMS chained %.3f px -> refined "
              "%.3f px -> BA %.3f px; job %.3f s\n",
              mean, meanRefined, worst, worstVisible, r.rms_chained_px, r.rms_refined_px,
              r.rms_bundle_adjusted_px, t.seconds);
  std::printf("[ bundle adj.  ] %d tracks (%d rejected), %d observations, %d iterations, %.3f s; "
              "track RMS chained %.3f -> refined %.3f -> BA %.3f px\n",
              r.ba_tracks, r.ba_rejected_tracks, r.ba_observations, r.ba_iterations, r.ba_seconds,
              r.track_rms_initial_px, r.track_rms_refined_px, r.track_rms_bundle_adjusted_px);
  // Measured (seed 7): mean corner error 0.839 px before BA -> 0.375 px after; track RMS
  // 0.054 -> 0.040 px; 3585 tracks kept, 650 rejected.
  ASSERT_TRUE(r.bundle_adjusted);
  EXPECT_GT(r.ba_tracks, 1000);
  EXPECT_LT(r.track_rms_bundle_adjusted_px, 0.85 * r.track_rms_refined_px);
  EXPECT_LT(mean, 0.6 * meanRefined);
  EXPECT_LT(mean, 0.5);  // §4.4.1: residual < 1 px after BA; we ask a mean corner error <= 0.5 px
  EXPECT_LT(r.rms_refined_px, 0.5);
  EXPECT_LT(r.rms_bundle_adjusted_px, 0.5);
  // The reference maps by the pure offset translation.
  const auto& Href = t.result.frames[t.result.reference].to_mosaic;
  EXPECT_LT(geometry::cornerDistance(Href, geometry::translation(t.result.offset.x, t.result.offset.y), fs),
            1e-9);
  // The mosaic covers every footprint: the sizes agree with the truth's to a few pixels.
  EXPECT_NEAR(t.result.mosaic_size.width, t.seq.mosaic_size.width, 6);
  EXPECT_NEAR(t.result.mosaic_size.height, t.seq.mosaic_size.height, 6);
}

// Our mosaic pixel (x, y) sits at truth pixel (x, y) + (truth offset - our offset).
cv::Mat alignToTruth(const cv::Mat& ours, const Truth& t, int interp = cv::INTER_NEAREST) {
  const cv::Point2d d = t.seq.offset - t.result.offset;
  cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, d.x, 0, 1, d.y);
  cv::Mat out;
  cv::warpAffine(ours, out, M, t.seq.mosaic_size, interp, cv::BORDER_CONSTANT);
  return out;
}

void checkMedianMatchesTheFacadeWhereOcclusionIsMinority() {
  const Truth& t = buildingA();
  const cv::Mat median = alignToTruth(t.result.median, t);
  const cv::Mat cov = alignToTruth(t.result.coverage, t);
  // Minority-occluded or clean timelines (facade seen in more than half of the frames that
  // imaged the pixel), imaged at least 3 times, away from the footprint borders.
  cv::Mat region(t.seq.mosaic_size, CV_8U, cv::Scalar(0));
  for (int y = 0; y < region.rows; ++y)
    for (int x = 0; x < region.cols; ++x) {
      const int c = t.seq.coverage.at<unsigned char>(y, x);
      const int v = t.seq.occlusion_count.at<unsigned char>(y, x);
      if (c >= 3 && 2 * v > c && cov.at<unsigned char>(y, x) >= 3) region.at<unsigned char>(y, x) = 255;
    }
  cv::erode(region, region, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  ASSERT_GT(cv::countNonZero(region), region.total() / 4);
  cv::Mat diff;
  cv::absdiff(median, t.seq.facade, diff);
  const cv::Scalar mae = cv::mean(diff, region);
  const double err = (mae[0] + mae[1] + mae[2]) / 3.0;
  std::printf("[ median       ] mean abs error vs truth facade (minority/clean): %.2f gray levels\n",
              err);
  EXPECT_LT(err, 4.0);
}

void checkMadIsHighAndMaskedWhereMajorityOccluded() {
  const Truth& t = buildingA();
  const cv::Mat mad = alignToTruth(t.result.mad, t);
  const cv::Mat mask = alignToTruth(t.result.mask, t);
  // Majority- (not unanimously-) occluded timelines: the facade seen in at least one but
  // fewer than half of >= 4 frames.
  cv::Mat major(t.seq.mosaic_size, CV_8U, cv::Scalar(0)), clean = major.clone();
  for (int y = 0; y < major.rows; ++y)
    for (int x = 0; x < major.cols; ++x) {
      const int c = t.seq.coverage.at<unsigned char>(y, x);
      const int v = t.seq.occlusion_count.at<unsigned char>(y, x);
      if (c >= 4 && v >= 1 && 2 * v < c) major.at<unsigned char>(y, x) = 255;
      if (c >= 4 && v == c) clean.at<unsigned char>(y, x) = 255;
    }
  cv::erode(major, major, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  cv::erode(clean, clean, cv::getStructuringElement(cv::MORPH_RECT, {7, 7}));
  const int nMajor = cv::countNonZero(major);
  ASSERT_GT(nMajor, 100) << "the synthetic sequence should have majority-occluded timelines";
  cv::Mat high;
  cv::compare(mad, t.result.mad_threshold, high, cv::CMP_GT);
  const double highFrac = double(cv::countNonZero(high & major)) / nMajor;
  const double maskFrac = double(cv::countNonZero(mask & major)) / nMajor;
  const double cleanMasked = double(cv::countNonZero(mask & clean)) / cv::countNonZero(clean);
  std::printf("[ MAD          ] majority-occluded: %.1f%% above threshold %.2f, %.1f%% in mask; "
              "clean pixels in mask: %.1f%%\n",
              100 * highFrac, t.result.mad_threshold, 100 * maskFrac, 100 * cleanMasked);
  EXPECT_GT(highFrac, 0.8);
  EXPECT_GT(maskFrac, 0.8);
  // The mean-MAD rule flags ~e^-1 of an exponential distribution by design (§4.1.2); on the
  // clean facade that is brick texture under exposure changes. It must stay well below the
  // majority-occluded rate.
  EXPECT_LT(cleanMasked, 0.3);
  EXPECT_GT(maskFrac, 2.0 * cleanMasked);
  // Mean MAD over majority-occluded pixels is well above the mean over clean ones.
  EXPECT_GT(cv::mean(mad, major)[0], 2.0 * cv::mean(mad, clean)[0]);
}

void checkExposureGainsMatchTruth() {
  const Truth& t = buildingA();
  ASSERT_EQ(t.result.exposure.size(), t.seq.frames.size());
  const int ref = t.result.reference;
  double worst = 0.0;
  for (std::size_t i = 0; i < t.seq.frames.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double ours = t.result.exposure[i][c] / t.result.exposure[ref][c];
      const double truth = t.seq.frames[i].gain[c] / t.seq.frames[ref].gain[c];
      worst = std::max(worst, std::abs(ours / truth - 1.0));
    }
  std::printf("[ exposure     ] worst relative gain error vs truth: %.2f%%\n", 100 * worst);
  EXPECT_LT(worst, 0.015);
}

void checkOutputsAreConsistent() {
  const Truth& t = buildingA();
  const auto& r = t.result;
  EXPECT_EQ(r.median.type(), CV_8UC3);
  EXPECT_EQ(r.mad.type(), CV_32F);
  EXPECT_EQ(r.mad_vis.type(), CV_8U);
  EXPECT_EQ(r.mask.type(), CV_8U);
  for (const cv::Mat* m : {&r.median, &r.mad, &r.mad_vis, &r.mask, &r.coverage})
    EXPECT_EQ(m->size(), r.mosaic_size);
  double maxCov = 0;
  cv::minMaxLoc(r.coverage, nullptr, &maxCov);
  EXPECT_LE(maxCov, 18.0);
  EXPECT_GE(maxCov, 3.0);
  // No polluted pixel where nothing was imaged.
  cv::Mat none;
  cv::compare(r.coverage, 0, none, cv::CMP_EQ);
  EXPECT_EQ(cv::countNonZero(r.mask & none), 0);
  ASSERT_EQ(r.warped.size(), 18u);
  EXPECT_EQ(r.pair_points_a.size(), 17u);
  for (const auto& f : r.frames) {
    EXPECT_GE(f.inliers, 25);
    EXPECT_GE(f.matches, f.inliers);
  }
}

// One process generates and mosaics the 18-frame sequence once (ctest runs every TEST in its
// own process), then checks every property of it.
TEST(MosaicJob, BuildingASequence) {
  {
    SCOPED_TRACE("HomographiesAgreeWithTruthUpToTheOffset");
    checkHomographiesAgreeWithTruthUpToTheOffset();
  }
  {
    SCOPED_TRACE("MedianMatchesTheFacadeWhereOcclusionIsMinority");
    checkMedianMatchesTheFacadeWhereOcclusionIsMinority();
  }
  {
    SCOPED_TRACE("MadIsHighAndMaskedWhereMajorityOccluded");
    checkMadIsHighAndMaskedWhereMajorityOccluded();
  }
  {
    SCOPED_TRACE("ExposureGainsMatchTruth");
    checkExposureGainsMatchTruth();
  }
  {
    SCOPED_TRACE("OutputsAreConsistent");
    checkOutputsAreConsistent();
  }
}

synth::SyntheticSequence smallSequence(std::uint64_t seed = 3, int frames = 8) {
  return test::smallSequence(seed, frames);
}

TEST(MosaicJob, SameSeedSameResult) {
  const auto s = smallSequence();
  pipeline::MosaicJobOptions o;
  o.seed = 42;
  const auto a = pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
  const auto b = pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (std::size_t i = 0; i < a.frames.size(); ++i)
    for (int k = 0; k < 9; ++k)
      EXPECT_EQ(a.frames[i].to_mosaic.val[k], b.frames[i].to_mosaic.val[k]) << "frame " << i;
  ASSERT_EQ(a.median.size(), b.median.size());
  EXPECT_EQ(cv::norm(a.median, b.median, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.mad, b.mad, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.mask, b.mask, cv::NORM_INF), 0.0);
}

TEST(MosaicJob, MagsacAndAkazeAlsoRegister) {
  synth::SequenceOptions so;
  so.frames = 10;
  so.seed = 4;
  const auto s = synth::generateSequence(so);
  for (const char* variant : {"orb/magsac", "akaze/ransac"}) {
    pipeline::MosaicJobOptions o;
    o.features = std::string(variant).substr(0, std::string(variant).find('/'));
    o.estimator = std::string(variant).substr(std::string(variant).find('/') + 1);
    const auto r = pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
    for (std::size_t i = 0; i < s.frames.size(); ++i)
      EXPECT_LT(geometry::cornerDistance(toReference(r.frames[i].to_mosaic, r.offset),
                                     toReference(s.frames[i].to_mosaic, s.offset),
                                     s.frames[0].image.size()),
                3.0)
          << variant << " frame " << i;
  }
}

// A stop requested when the job reaches `stage` makes it throw Cancelled soon after.
void expectCancelledAt(const std::string& stage) {
  const auto s = smallSequence(5, 10);
  std::stop_source stop;
  std::chrono::steady_clock::time_point requested{};
  JobSinks sinks;
  sinks.progress = [&](double, const std::string& st) {
    if (st == stage && !stop.stop_requested()) {
      requested = std::chrono::steady_clock::now();
      stop.request_stop();
    }
  };
  JobContext ctx(sinks, stop.get_token());
  EXPECT_THROW(pipeline::runMosaicJob(framesOf(s), namesOf(s), {}, ctx), Cancelled) << stage;
  ASSERT_TRUE(stop.stop_requested()) << "stage '" << stage << "' was never reported";
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() -
                                                              requested).count();
  std::printf("[ cancel       ] at '%s': stopped %.1f ms after the request\n", stage.c_str(), ms);
}

TEST(MosaicJob, CancellationStopsEveryStage) {
  for (const char* stage : {"matching", "refining", "bundle adjustment", "warping", "median"})
    expectCancelledAt(stage);
}

TEST(MosaicJob, CancellationFromAnotherThread) {
  const auto s = smallSequence(6, 12);
  std::stop_source stop;
  JobContext ctx(JobSinks{}, stop.get_token());
  std::jthread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    stop.request_stop();
  });
  EXPECT_THROW(pipeline::runMosaicJob(framesOf(s), namesOf(s), {}, ctx), Cancelled);
}

TEST(MosaicJob, BlankSequenceIsAnInputErrorNamingTheFrames) {
  std::vector<cv::Mat> frames(4, cv::Mat(200, 300, CV_8UC3, cv::Scalar(128, 130, 132)));
  const std::vector<std::string> names = {"wall_000.png", "wall_001.png", "wall_002.png",
                                          "wall_003.png"};
  try {
    pipeline::runMosaicJob(frames, names, {}, JobContext());
    FAIL() << "a featureless sequence was registered";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("wall_000.png"), std::string::npos) << msg;
    EXPECT_NE(msg.find("wall_001.png"), std::string::npos) << msg;
    EXPECT_NE(msg.find("cannot register"), std::string::npos) << msg;
  }
}

TEST(MosaicJob, MosaicSizeLimitIsAClearError) {
  // Frames are dropped (end first) to fit the limit; when even two do not fit, an error.
  const auto s = smallSequence(9, 8);
  pipeline::MosaicJobOptions o;
  o.max_mosaic_pixels = 1000;
  try {
    pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("limit 1000"), std::string::npos) << e.what();
  }
}

TEST(MosaicJob, BadOptionsAndInputs) {
  pipeline::MosaicJobOptions o;
  o.features = "sift";
  EXPECT_THROW(o.Check(), OptionError);
  o = {};
  o.threshold = "median";
  EXPECT_THROW(o.Check(), OptionError);
  o = {};
  o.reference = 10;
  const auto s = smallSequence(10, 8);
  EXPECT_THROW(pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext()), OptionError);
  EXPECT_THROW(pipeline::runMosaicJob({s.frames[0].image}, {"a.png"}, {}, JobContext()), InputError);
  std::vector<cv::Mat> mixed = {s.frames[0].image, s.frames[1].image(cv::Rect(0, 0, 100, 100))};
  try {
    pipeline::runMosaicJob(mixed, {"a.png", "b.png"}, {}, JobContext());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("b.png"), std::string::npos) << e.what();
  }
}

TEST(MosaicJob, ExplicitReferenceFrame) {
  const auto s = smallSequence(11, 8);
  pipeline::MosaicJobOptions o;
  o.reference = 1;
  const auto r = pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
  EXPECT_EQ(r.reference, 1);
  // Relative geometry is the same whatever the reference: frame 2 relative to frame 1.
  const geometry::Homography ours = r.frames[1].to_mosaic.inv() * r.frames[2].to_mosaic;
  const geometry::Homography truth = s.frames[1].to_mosaic.inv() * s.frames[2].to_mosaic;
  EXPECT_LT(geometry::cornerDistance(ours, truth, s.frames[0].image.size()), 2.0);
}

TEST(Warp, MaskExcludesTheBorderAndImageIsZeroOutside) {
  cv::Mat frame(40, 60, CV_8UC3, cv::Scalar(200, 100, 50));
  const auto wf = mosaic::warpFrame(frame, geometry::translation(10.5, 5.25), {100, 60});
  const cv::Mat full = wf.fullMask({100, 60});
  // The frame covers x in [10.5, 69.5], y in [5.25, 44.25]; interior pixels are valid, the
  // bilinear blend at the border is not.
  EXPECT_EQ(full.at<unsigned char>(20, 40), 255);
  EXPECT_EQ(full.at<unsigned char>(20, 10), 0);
  EXPECT_EQ(full.at<unsigned char>(20, 11), 0);  // eroded 1 px
  EXPECT_EQ(full.at<unsigned char>(3, 40), 0);
  const cv::Mat img = wf.fullImage({100, 60});
  EXPECT_EQ(img.at<cv::Vec3b>(20, 40), cv::Vec3b(200, 100, 50));
  EXPECT_EQ(img.at<cv::Vec3b>(20, 5), cv::Vec3b(0, 0, 0));
  // Every valid pixel is an unblended frame pixel (no black border mixed in).
  int bad = 0;
  for (int y = 0; y < wf.mask.rows; ++y)
    for (int x = 0; x < wf.mask.cols; ++x)
      if (wf.mask.at<unsigned char>(y, x) && wf.image.at<cv::Vec3b>(y, x) != cv::Vec3b(200, 100, 50))
        ++bad;
  EXPECT_EQ(bad, 0);
}

}  // namespace

// ---------------------------------------------------------------- bundle adjustment (§4.1.1)

namespace {

double meanCornerError(const std::vector<geometry::Homography>& to_ref, const synth::SyntheticSequence& s) {
  double sum = 0.0;
  for (std::size_t t = 0; t < s.frames.size(); ++t)
    sum += geometry::cornerDistance(to_ref[t], toReference(s.frames[t].to_mosaic, s.offset),
                                s.frames[0].image.size());
  return sum / static_cast<double>(s.frames.size());
}

}  // namespace

// A second, smaller sequence: Huber and Cauchy both lower the track RMS and the corner error
// against the truth, and the adjustment is repeatable.
TEST(BundleAdjustment, HuberAndCauchyLowerTheErrorRepeatably) {
  const auto s = smallSequence(3, 10);
  const auto frames = framesOf(s);
  const auto reg = mosaic::registerSequence(frames, namesOf(s), {}, JobContext());
  mosaic::BundleAdjustOptions bo;
  const auto tracks = mosaic::buildTracks(frames, reg, bo, JobContext());
  const double before = meanCornerError(reg.to_reference, s);
  for (auto loss : {mosaic::RobustLoss::Huber, mosaic::RobustLoss::Cauchy}) {
    bo.loss = loss;
    const auto a = mosaic::bundleAdjust(tracks, reg.to_reference, reg.reference, frames[0].size(), bo, {});
    const auto b = mosaic::bundleAdjust(tracks, reg.to_reference, reg.reference, frames[0].size(), bo, {});
    for (std::size_t t = 0; t < frames.size(); ++t) EXPECT_EQ(a.to_reference[t], b.to_reference[t]);
    const double after = meanCornerError(a.to_reference, s);
    std::printf("[ bundle adj.  ] %s: %d tracks (%d rejected); track RMS %.3f -> %.3f px; corner "
                "error %.3f -> %.3f px\n",
                mosaic::toString(loss).c_str(), a.tracks, a.rejected_tracks, a.rms_before_px,
                a.rms_after_px, before, after);
    ASSERT_TRUE(a.applied);
    EXPECT_LT(a.rms_after_px, 0.95 * a.rms_before_px);
    EXPECT_LT(after, before);
  }
}

TEST(BundleAdjustment, BadOptionsAreOptionErrors) {
  mosaic::BundleAdjustOptions bo;
  bo.span = 0;
  EXPECT_THROW(bo.Check(), OptionError);
  bo = {};
  bo.loss_scale_px = 0.0;
  EXPECT_THROW(bo.Check(), OptionError);
  EXPECT_THROW(mosaic::parseRobustLoss("l1"), OptionError);
  pipeline::MosaicJobOptions mo;
  mo.ba_loss = "tukey";
  EXPECT_THROW(mo.Check(), OptionError);
}

// ---------------------------------------------------------------- radial undistortion

TEST(Lens, DistortAndUndistortPointsAreInverse) {
  const cv::Size size(300, 200);
  for (const mosaic::RadialDistortion d :
       {mosaic::RadialDistortion{-0.2, 0.05, 0.0}, mosaic::RadialDistortion{0.15, 0.0, 250.0}}) {
    for (const cv::Point2d p : {cv::Point2d(0, 0), cv::Point2d(299, 199), cv::Point2d(150, 10),
                                cv::Point2d(149.5, 99.5)}) {
      const cv::Point2d q = mosaic::undistortPoint(mosaic::distortPoint(p, size, d), size, d);
      EXPECT_NEAR(q.x, p.x, 1e-6);
      EXPECT_NEAR(q.y, p.y, 1e-6);
    }
  }
  // Barrel: corners move toward the centre in the recorded image.
  const cv::Point2d c = mosaic::distortPoint({0, 0}, size, {-0.2, 0.0, 0.0});
  EXPECT_GT(c.x, 1.0);
  EXPECT_GT(c.y, 1.0);
  EXPECT_THROW((mosaic::RadialDistortion{2.0, 0.0, 0.0}.Check()), OptionError);
  EXPECT_THROW((mosaic::RadialDistortion{0.0, 0.0, -1.0}.Check()), OptionError);
  pipeline::MosaicJobOptions mo;
  mo.k1 = 5.0;
  EXPECT_THROW(mo.Check(), OptionError);
}

// A barrel lens (k1 = -0.12) on the synthetic sequence: registering the recorded frames as they
// are leaves the homography model wrong; with k1 given, the frames are undistorted first and the
// registration matches the pinhole truth again.
TEST(Lens, UndistortionRestoresTheRegistration) {
  const auto s = smallSequence(4, 8);
  const mosaic::RadialDistortion lens{-0.12, 0.0, 0.0};
  std::vector<cv::Mat> recorded;
  for (const auto& f : s.frames) recorded.push_back(mosaic::distortFrame(f.image, lens));
  const auto cornerError = [&](const pipeline::MosaicJobResult& r) {
    double sum = 0.0;
    for (std::size_t t = 0; t < s.frames.size(); ++t)
      sum += geometry::cornerDistance(toReference(r.frames[t].to_mosaic, r.offset),
                                  toReference(s.frames[t].to_mosaic, s.offset),
                                  s.frames[0].image.size());
    return sum / static_cast<double>(s.frames.size());
  };
  pipeline::MosaicJobOptions plain;
  plain.keep_warped = false;
  double ePlain = std::numeric_limits<double>::infinity();
  try {
    ePlain = cornerError(pipeline::runMosaicJob(recorded, namesOf(s), plain, JobContext()));
  } catch (const InputError&) {
    // A registration failure is also "not restored"; the comparison below still holds.
  }
  pipeline::MosaicJobOptions withLens = plain;
  withLens.k1 = lens.k1;
  const auto r = pipeline::runMosaicJob(recorded, namesOf(s), withLens, JobContext());
  const double eLens = cornerError(r);
  std::printf("[ lens         ] k1 = %.2f: mean corner error vs truth %.3f px as recorded, %.3f px "
              "undistorted\n", lens.k1, ePlain, eLens);
  ASSERT_EQ(r.undistorted.size(), s.frames.size());
  EXPECT_LT(eLens, 1.0);
  EXPECT_LT(eLens, 0.5 * ePlain);
}

namespace {
// Median angle (degrees) of the median mosaic's long line segments from the nearer mosaic axis,
// over segments within 10° of it: the facade's window rows and roofline (>= 25 px) and window
// sides (>= 12 px; the windows are short), short segments having angle noise of their own.
struct AxisDeviation {
  double horizontal = 0.0, vertical = 0.0;
  int segments = 0;
};
AxisDeviation axisDeviation(const cv::Mat& median, const cv::Mat& coverage) {
  const auto segs = geometry::detectSegments(median, geometry::RectifyOptions{});
  // Not the edges of the frames' footprints (the black padding): only segments well inside.
  cv::Mat inside;
  cv::erode(coverage > 0, inside, cv::getStructuringElement(cv::MORPH_RECT, {15, 15}), {-1, -1}, 1,
            cv::BORDER_CONSTANT, 0);
  const auto in = [&](const cv::Point2d& p) {
    const cv::Point q(cvRound(p.x), cvRound(p.y));
    return q.x >= 0 && q.y >= 0 && q.x < inside.cols && q.y < inside.rows && inside.at<uchar>(q);
  };
  std::vector<double> h, v;
  for (const auto& s : segs) {
    if (s.length() < 12.0 || !in(s.a) || !in(s.b)) continue;
    const cv::Point2d d = s.b - s.a;
    double a = std::atan2(d.y, d.x) * 180.0 / CV_PI;  // (-180, 180]
    a = std::fmod(a + 180.0, 180.0);                  // [0, 180)
    const double toH = std::min(a, 180.0 - a), toV = std::abs(a - 90.0);
    if (toH < 10.0 && s.length() >= 25.0) h.push_back(toH);
    else if (toV < 10.0) v.push_back(toV);
  }
  const auto medianOf = [](std::vector<double>& x) {
    if (x.empty()) return 90.0;
    std::nth_element(x.begin(), x.begin() + std::ptrdiff_t(x.size() / 2), x.end());
    return x[x.size() / 2];
  };
  AxisDeviation out;
  out.segments = static_cast<int>(h.size() + v.size());
  out.horizontal = medianOf(h);
  out.vertical = medianOf(v);
  return out;
}
}  // namespace

// §4.1.1 footnote (optional affine rectification): with rectify the facade's horizontal and
// vertical edges run along the mosaic axes. The synthetic camera looks at the facade slightly
// obliquely, so without it the reference view's perspective slants them. Measured on seed 3
// (8 frames 300x200), median angle from the axis: horizontal 0.87° -> 0.00°, vertical 3.57° ->
// 1.03° (metric rectification: both vanishing points finite). The vertical bound is looser:
// the window sides are 12-20 px segments, whose angle LSD resolves to about a degree.
TEST(MosaicJob, RectifyAlignsTheFacadeWithTheAxes) {
  const auto s = smallSequence();
  pipeline::MosaicJobOptions o;
  const auto plain = pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
  o.rectify = true;
  const auto rect = pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
  ASSERT_TRUE(rect.rectified);
  EXPECT_FALSE(plain.rectified);
  // The documented relation: to_mosaic(reference) = translation(offset) * rectification.
  const geometry::Homography expect = geometry::normalized(
      geometry::translation(rect.offset.x, rect.offset.y) * rect.rectification);
  const geometry::Homography got = geometry::normalized(rect.frames[rect.reference].to_mosaic);
  for (int k = 0; k < 9; ++k) EXPECT_NEAR(got.val[k], expect.val[k], 1e-6) << k;
  const AxisDeviation a = axisDeviation(plain.median, plain.coverage),
                      b = axisDeviation(rect.median, rect.coverage);
  std::printf("[ rectify      ] median deviation from the axes: horizontal %.2f -> %.2f deg, vertical "
              "%.2f -> %.2f deg (%d -> %d segments), metric %d, mosaic %dx%d -> %dx%d\n",
              a.horizontal, b.horizontal, a.vertical, b.vertical, a.segments, b.segments,
              int(rect.rectification_metric), plain.mosaic_size.width, plain.mosaic_size.height,
              rect.mosaic_size.width, rect.mosaic_size.height);
  ASSERT_GT(b.segments, 10);
  EXPECT_LT(b.horizontal, 0.5);
  EXPECT_LT(b.vertical, 1.5);
  EXPECT_LT(b.horizontal, a.horizontal);
  EXPECT_LT(b.vertical, 0.5 * a.vertical);
  // Registration quality is untouched: rectification is one homography applied to all frames.
  EXPECT_NEAR(rect.rms_bundle_adjusted_px, plain.rms_bundle_adjusted_px, 1e-9);
}

TEST(MosaicJob, RectifyOnAFeaturelessReferenceIsAClearError) {
  // Frames with texture for registration but no straight lines at all: random blobs.
  std::vector<cv::Mat> frames;
  Rng rng(7);
  cv::Mat world(400, 900, CV_8UC3, cv::Scalar(120, 120, 120));
  for (int i = 0; i < 900; ++i)
    cv::circle(world, {rng.uniformInt(0, 899), rng.uniformInt(0, 399)}, rng.uniformInt(2, 6),
               cv::Scalar(rng.uniformInt(0, 255), rng.uniformInt(0, 255), rng.uniformInt(0, 255)),
               cv::FILLED, cv::LINE_AA);
  cv::GaussianBlur(world, world, {0, 0}, 1.2);
  for (int t = 0; t < 6; ++t) frames.push_back(world(cv::Rect(40 * t, 60, 300, 200)).clone());
  pipeline::MosaicJobOptions o;
  o.rectify = true;
  o.bundle_adjust = false;
  try {
    pipeline::runMosaicJob(frames, {}, o, JobContext());
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rectify"), std::string::npos) << e.what();
  }
}
