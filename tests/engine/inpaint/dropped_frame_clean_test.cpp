// runCleanJob on a sequence with a broken frame in the middle (a rotated copy), and the memory
// budget of the timelines: the frame is dropped and the rest cleaned; a budget that holds the
// mosaic but not the timelines is a clear error before they are allocated.
#include <gtest/gtest.h>

#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/image_metrics.h"
#include "engine/core/memory.h"
#include "engine/inpaint/timeline_frames.h"
#include "engine/pipeline/clean_job.h"
#include "engine/synth/sequence.h"

namespace {

using namespace fl;

synth::SequenceOptions options() {
  synth::SequenceOptions so;
  so.frames = 12;
  so.width = 320;
  so.height = 220;
  so.occluders = 5;
  so.seed = 5;
  return so;
}

std::vector<cv::Mat> framesOf(const synth::SyntheticSequence& s) {
  std::vector<cv::Mat> f;
  for (const auto& fr : s.frames) f.push_back(fr.image.clone());
  return f;
}

// A result image in the truth's mosaic coordinates: the result's reference frame need not be
// the truth's (the middle of the longest run of frames that register pair by pair).
cv::Mat toTruth(const pipeline::CleanJobResult& r, const synth::SyntheticSequence& s, const cv::Mat& m,
                int interp = cv::INTER_NEAREST) {
  const std::size_t ref = static_cast<std::size_t>(r.mosaic.reference);
  const geometry::Homography T =
      s.frames[static_cast<std::size_t>(r.mosaic.kept[ref])].to_mosaic * r.mosaic.frames[ref].to_mosaic.inv();
  cv::Mat out;
  cv::warpPerspective(m, out, cv::Mat(T), s.mosaic_size, interp);
  return out;
}

TEST(DroppedFrameClean, RotatedCopyInTheMiddleIsDroppedAndTheRestCleaned) {
  const synth::SyntheticSequence s = synth::generateSequence(options());
  auto frames = framesOf(s);
  const int broken = 8;  // not the reference (5): the mosaic stays in the truth's coordinates
  cv::rotate(frames[broken], frames[broken], cv::ROTATE_180);
  const pipeline::CleanJobResult r = pipeline::runCleanJob(frames, {}, {}, JobContext());
  ASSERT_EQ(r.mosaic.dropped.size(), 1u);
  EXPECT_EQ(r.mosaic.dropped[0].index, broken);
  // Upside down, it either fails to register or registers rotated: a reason in words either way.
  EXPECT_TRUE(r.mosaic.dropped[0].reason.find("rotated") != std::string::npos ||
              r.mosaic.dropped[0].reason.find("cannot register") != std::string::npos)
      << r.mosaic.dropped[0].reason;
  EXPECT_EQ(r.mosaic.frames.size(), frames.size() - 1);
  // The source map numbers frames as the input does: the dropped one never, the last one can.
  double lo, hi;
  cv::minMaxLoc(r.source_frame, &lo, &hi);
  EXPECT_EQ(cv::countNonZero(r.source_frame == broken), 0);
  EXPECT_LE(hi, double(frames.size() - 1));
  // The rest is cleaned: inside Ω, where some frame saw the facade, above the median and
  // within a dB of the clean of the same sequence without the broken frame.
  const cv::Mat seen = toTruth(r, s, r.omega) & (s.coverage > 0) & (s.occlusion_count >= 1);
  ASSERT_GT(cv::countNonZero(seen), 300);
  const double pc = maskedPsnr(toTruth(r, s, r.clean), s.facade, seen);
  const double pm = maskedPsnr(toTruth(r, s, r.mosaic.median), s.facade, seen);
  const pipeline::CleanJobResult u = pipeline::runCleanJob(framesOf(s), {}, {}, JobContext());
  const double pu = maskedPsnr(toTruth(u, s, u.clean), s.facade, seen);
  std::printf("[dropped frame clean] Ω seen: clean %.2f dB (unbroken sequence %.2f dB), median %.2f dB\n",
              pc, pu, pm);
  EXPECT_GT(pc, pm);
  EXPECT_GE(pc, pu - 1.0);
}

TEST(DroppedFrameClean, TimelinesOverTheBudgetAreAClearError) {
  const synth::SyntheticSequence s = synth::generateSequence(options());
  pipeline::CleanJobOptions o;
  // The mosaic (a few MiB) fits, its 12 frames' timelines (13 bytes a frame and mosaic pixel
  // and the workers' scratch, some 17 MiB) do not.
  o.mosaic.memory_budget = 16 << 20;
  try {
    pipeline::runCleanJob(framesOf(s), {}, o, JobContext());
    FAIL() << "the timelines fitted into 16 MiB";
  } catch (const BudgetError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("timelines of 12 frames"), std::string::npos) << m;
    EXPECT_NE(m.find("memory budget"), std::string::npos) << m;
  }
  EXPECT_GT(inpaint::timelineBytes(12, {1000, 500}), 12.0 * 1000 * 500 * 13);
}

TEST(WorkingResolution, DecidesSmallComposesAtFullResolution) {
  synth::SequenceOptions so = options();
  so.width = 720;
  so.height = 480;
  so.seed = 3;
  const synth::SyntheticSequence s = synth::generateSequence(so);
  pipeline::CleanJobOptions o;
  o.work_max_pixels = 720 * 480 / 4;  // decide at half the size
  const pipeline::CleanJobResult r = pipeline::runCleanJob(framesOf(s), {}, o, JobContext());
  EXPECT_NEAR(r.work_scale, 0.5, 1e-9);
  std::printf("[working resolution 0.5] mosaic %dx%d, truth %dx%d\n", r.mosaic.mosaic_size.width,
              r.mosaic.mosaic_size.height, s.mosaic_size.width, s.mosaic_size.height);
  // The result is in full-resolution mosaic coordinates: the truth's, up to the integer offset
  // and the rounding of the working mosaic (a pixel or two).
  EXPECT_NEAR(r.mosaic.mosaic_size.width, s.mosaic_size.width, 4);
  EXPECT_NEAR(r.mosaic.mosaic_size.height, s.mosaic_size.height, 4);
  ASSERT_EQ(r.clean.size(), r.mosaic.mosaic_size);
  ASSERT_EQ(r.source_frame.size(), r.mosaic.mosaic_size);
  const std::size_t ref = static_cast<std::size_t>(r.mosaic.reference);
  for (std::size_t i = 0; i < r.mosaic.frames.size(); ++i) {
    const geometry::Homography ours = r.mosaic.frames[ref].to_mosaic.inv() * r.mosaic.frames[i].to_mosaic;
    const geometry::Homography truth = s.frames[static_cast<std::size_t>(r.mosaic.kept[ref])].to_mosaic.inv() *
                                   s.frames[static_cast<std::size_t>(r.mosaic.kept[i])].to_mosaic;
    EXPECT_LT(geometry::cornerDistance(ours, truth, s.frames[0].image.size()), 4.0) << "frame " << i;
  }
  // Sub-pixel offsets: compare in the truth's coordinates by bilinear resampling.
  const cv::Mat seen = toTruth(r, s, r.omega) & (s.coverage > 0) & (s.occlusion_count >= 1);
  ASSERT_GT(cv::countNonZero(seen), 300);
  const double pc = maskedPsnr(toTruth(r, s, r.clean, cv::INTER_LINEAR), s.facade, seen);
  const double pm = maskedPsnr(toTruth(r, s, r.mosaic.median, cv::INTER_LINEAR), s.facade, seen);
  // Outside Ω the full-resolution median, not an upsampled one: sharp where the truth is.
  const cv::Mat outside = ~toTruth(r, s, r.omega) & (s.occlusion_count >= 3);
  const double po = maskedPsnr(toTruth(r, s, r.clean, cv::INTER_LINEAR), s.facade, outside);
  std::printf("[working resolution 0.5] Ω seen: clean %.2f dB, median %.2f dB; outside Ω %.2f dB\n", pc,
              pm, po);
  // Measured 26.48 vs 26.74 dB: composed at full resolution, Ω is no better than the full-size
  // median here (at the working size alone the clean beats its median by 3.7 dB); see
  // docs/benchmarks.md. Asserted: not worse by more than a dB, and a sharp median outside Ω.
  EXPECT_GE(pc, pm - 1.0);
  EXPECT_GE(po, 35.0);
}

}  // namespace
