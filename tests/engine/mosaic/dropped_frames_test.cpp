// Bad frames in a sequence and the memory budget (engine/mosaic/plausibility, registration,
// pipeline::runMosaicJob): a frame that is another scene, a rotated copy or a mirror is dropped
// with its reason and the rest registered; a buffer over the budget is a clear error raised
// before the allocation.
#include <gtest/gtest.h>

#include <string>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/memory.h"
#include "engine/mosaic/plausibility.h"
#include "engine/mosaic/registration.h"
#include "engine/pipeline/mosaic_job.h"
#include "engine/synth/sequence.h"
#include "tests/engine/mosaic/sequence_frames.h"

namespace {

using namespace fl;

synth::SyntheticSequence sequence(std::uint64_t seed, int frames) { return test::smallSequence(seed, frames); }

using fl::test::framesOf;
using fl::test::namesOf;

// Every kept frame registered within `tol` px of the truth, relative to the kept reference
// frame (which need not be the truth's: the reference is the middle of the longest run of
// frames that register pair by pair).
void expectRegistered(const pipeline::MosaicJobResult& r, const synth::SyntheticSequence& s, double tol) {
  const int ref = r.reference, refInput = r.kept[static_cast<std::size_t>(ref)];
  for (std::size_t i = 0; i < r.frames.size(); ++i) {
    const int t = r.kept[i];
    const geometry::Homography ours = r.frames[static_cast<std::size_t>(ref)].to_mosaic.inv() * r.frames[i].to_mosaic;
    const geometry::Homography truth = s.frames[static_cast<std::size_t>(refInput)].to_mosaic.inv() *
                                   s.frames[static_cast<std::size_t>(t)].to_mosaic;
    EXPECT_LT(geometry::cornerDistance(ours, truth, s.frames[0].image.size()), tol) << "frame " << t;
  }
}

TEST(Plausibility, CameraMotionsPassBrokenOnesAreNamed) {
  const mosaic::PlausibilityOptions o;
  const cv::Size size(300, 200);
  EXPECT_EQ(mosaic::implausiblePair(geometry::Homography::eye(), size, o), "");
  EXPECT_EQ(mosaic::implausiblePair(geometry::translation(-60, 4), size, o), "");
  EXPECT_EQ(mosaic::implausibleChain(geometry::translation(-600, 10), size, o), "");
  // 180 degrees about the centre: area, convexity and scale are those of a translation.
  const geometry::Homography rot180 = geometry::translation(300, 200) * geometry::Homography(-1, 0, 0, 0, -1, 0, 0, 0, 1);
  EXPECT_NE(mosaic::implausiblePair(rot180, size, o).find("rotated by 180"), std::string::npos)
      << mosaic::implausiblePair(rot180, size, o);
  const geometry::Homography mirror = geometry::translation(300, 0) * geometry::Homography(-1, 0, 0, 0, 1, 0, 0, 0, 1);
  EXPECT_NE(mosaic::implausiblePair(mirror, size, o).find("mirrors"), std::string::npos);
  const geometry::Homography big(5, 0, 0, 0, 5, 0, 0, 0, 1);
  EXPECT_NE(mosaic::implausiblePair(big, size, o).find("area"), std::string::npos);
  // w runs from 1 to 1 + 0.01 * 300 = 4 across the frame: a grazing view.
  const geometry::Homography grazing(1, 0, 0, 0, 1, 0, 0.01, 0, 1);
  EXPECT_NE(mosaic::implausibleChain(grazing, size, o).find("projective"), std::string::npos)
      << mosaic::implausibleChain(grazing, size, o);
  const geometry::Homography behind(1, 0, 0, 0, 1, 0, -0.01, 0, 1);  // w < 0 on the right
  EXPECT_NE(mosaic::implausibleChain(behind, size, o).find("behind the camera"), std::string::npos);
  EXPECT_NE(mosaic::implausiblePair(geometry::translation(400, 0), size, o).find("frame diagonals"),
            std::string::npos);
  mosaic::PlausibilityOptions bad;
  bad.max_pair_area_ratio = 0.5;
  EXPECT_THROW(bad.Check(), OptionError);
}

TEST(DroppedFrames, UnrelatedFrameInTheMiddleIsDroppedTheRestRegistered) {
  const auto s = sequence(8, 8);
  auto frames = framesOf(s);
  cv::Mat noise(frames[2].size(), CV_8UC3);
  cv::randu(noise, 0, 255);
  cv::GaussianBlur(noise, noise, {0, 0}, 2.0);
  frames[2] = noise;
  const auto r = pipeline::runMosaicJob(frames, namesOf(s), {}, JobContext());
  ASSERT_EQ(r.dropped.size(), 1u);
  EXPECT_EQ(r.dropped[0].index, 2);
  EXPECT_EQ(r.dropped[0].name, "frame_002.png");
  EXPECT_NE(r.dropped[0].reason.find("cannot register"), std::string::npos) << r.dropped[0].reason;
  EXPECT_EQ(r.kept, (std::vector<int>{0, 1, 3, 4, 5, 6, 7}));
  ASSERT_EQ(r.frames.size(), 7u);
  EXPECT_EQ(r.frames[2].name, "frame_003.png");
  expectRegistered(r, s, 3.0);
}

TEST(DroppedFrames, RotatedCopiesAreDroppedWithTheirRotation) {
  const auto s = sequence(12, 9);
  auto frames = framesOf(s);
  cv::rotate(frames[6], frames[6], cv::ROTATE_180);
  // A 40-degree rotated copy of its own frame (same size, corners cut off).
  cv::Mat R = cv::getRotationMatrix2D({150, 100}, 40.0, 1.0), rotated;
  cv::warpAffine(frames[2], rotated, R, frames[2].size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  frames[2] = rotated;
  std::vector<std::string> logged;
  JobSinks sinks;
  sinks.log = [&](LogLevel level, const std::string& m) {
    if (level == LogLevel::Warning) logged.push_back(m);
  };
  const auto r = pipeline::runMosaicJob(frames, namesOf(s), {}, JobContext(sinks, {}));
  ASSERT_EQ(r.dropped.size(), 2u);
  EXPECT_EQ(r.dropped[0].index, 2);
  EXPECT_EQ(r.dropped[1].index, 6);
  for (const auto& d : r.dropped) EXPECT_FALSE(d.reason.empty());
  // Upside down, it either fails to register or registers rotated: a reason in words either way.
  EXPECT_TRUE(r.dropped[1].reason.find("rotated") != std::string::npos ||
              r.dropped[1].reason.find("cannot register") != std::string::npos)
      << r.dropped[1].reason;
  // One warning per dropped frame, naming it.
  ASSERT_EQ(logged.size(), 2u);
  EXPECT_NE(logged[0].find("frame_002.png"), std::string::npos) << logged[0];
  EXPECT_NE(logged[1].find("frame_006.png"), std::string::npos) << logged[1];
  EXPECT_EQ(r.frames.size(), 7u);
  expectRegistered(r, s, 3.0);
}

// The walk with two broken frames: 4 replaced by blurred noise (another scene), 7 turned
// upside down, so the good frames form runs of 4, 2 and 4 adjacent pairs.
namespace {
std::vector<cv::Mat> withTwoBrokenFrames(const synth::SyntheticSequence& s) {
  auto frames = framesOf(s);
  cv::Mat noise(frames[4].size(), CV_8UC3);
  cv::randu(noise, 0, 255);
  cv::GaussianBlur(noise, noise, {0, 0}, 2.0);
  frames[4] = noise;
  cv::rotate(frames[7], frames[7], cv::ROTATE_180);
  return frames;
}
}  // namespace

// Two broken frames on either side of the middle (another scene before it, an upside-down copy
// after it) split the walk into runs of 4, 2 and 4 adjacent pairs. The reference stays the
// middle frame (§4.1.1): the frames beside a broken one register to each other across it, and
// the reference choice counts those chains too.
TEST(DroppedFrames, BrokenFramesBesideTheMiddleDoNotMoveTheReference) {
  const auto s = sequence(8, 12);
  const auto frames = withTwoBrokenFrames(s);
  const auto reg = mosaic::registerSequence(frames, namesOf(s), {}, JobContext());
  ASSERT_EQ(reg.dropped.size(), 2u);
  EXPECT_EQ(reg.dropped[0].index, 4);
  EXPECT_EQ(reg.dropped[1].index, 7);
  EXPECT_EQ(reg.kept, (std::vector<int>{0, 1, 2, 3, 5, 6, 8, 9, 10, 11}));
  ASSERT_GE(reg.reference, 0);
  EXPECT_EQ(reg.kept[static_cast<std::size_t>(reg.reference)], mosaic::defaultReference(12));
  const int refInput = reg.kept[static_cast<std::size_t>(reg.reference)];
  for (std::size_t i = 0; i < reg.kept.size(); ++i) {
    const int t = reg.kept[i];
    const geometry::Homography truth = s.frames[static_cast<std::size_t>(refInput)].to_mosaic.inv() *
                                       s.frames[static_cast<std::size_t>(t)].to_mosaic;
    EXPECT_LT(geometry::cornerDistance(reg.to_reference[i], truth, s.frames[0].image.size()), 3.0) << "frame " << t;
  }
}

// The same walk on another facade (seed 21): the pair registered across the noise frame
// (3 -> 5) finds a homography ~50 px off at the corners (the repeated lattice matches a wrong
// plane as well as the right one), and the direct pass then confirmed it: frames 0-3 ended
// 36-45 px off. The pair is now checked against the motion of the steady pairs beside the
// gap and rejected (frame 3 dropped, named); the frames beyond register across the wider gap.
TEST(DroppedFrames, APairAcrossABrokenFrameDoesNotLockOneWindowOff) {
  const auto s = sequence(21, 12);
  const auto frames = withTwoBrokenFrames(s);
  const auto r = pipeline::runMosaicJob(frames, namesOf(s), {}, JobContext());
  ASSERT_GE(r.dropped.size(), 2u);
  bool named = false;
  for (const auto& d : r.dropped) named = named || d.reason.find("one period off") != std::string::npos;
  EXPECT_TRUE(named);
  EXPECT_GE(r.kept.size(), 8u);
  expectRegistered(r, s, 3.0);
  mosaic::RegistrationOptions o;
  o.max_skip_deviation = -1.0;
  EXPECT_THROW(o.Check(), OptionError);
}

TEST(DroppedFrames, OversizedFootprintDropsTheEndFrameNotTheSequence) {
  const auto s = sequence(8, 8);
  pipeline::MosaicJobOptions o;
  const auto all = pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
  ASSERT_TRUE(all.dropped.empty());
  // A limit just below the full mosaic: an end frame goes, with the limit as its reason.
  o.max_mosaic_pixels = all.mosaic_size.area() - 1;
  const auto r = pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
  ASSERT_GE(r.dropped.size(), 1u);
  EXPECT_TRUE(r.dropped[0].index == 0 || r.dropped[0].index == 7) << r.dropped[0].index;
  EXPECT_NE(r.dropped[0].reason.find("limit"), std::string::npos) << r.dropped[0].reason;
  EXPECT_LE(r.mosaic_size.area(), o.max_mosaic_pixels);
  EXPECT_EQ(r.frames.size() + r.dropped.size(), 8u);
  expectRegistered(r, s, 3.0);
}

TEST(MemoryBudget, TooSmallABudgetIsAClearErrorBeforeAllocating) {
  const auto s = sequence(10, 6);
  pipeline::MosaicJobOptions o;
  o.memory_budget = 64 * 1024;  // less than the frames' grey images
  try {
    pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
    FAIL() << "a 64 KiB budget was enough";
  } catch (const BudgetError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("memory budget of 64.0 KiB"), std::string::npos) << m;
    EXPECT_NE(m.find("6 frames of 300x200"), std::string::npos) << m;
  }
  // Enough for the features, not for the canvas and the stabilised frames.
  o.memory_budget = 1 << 20;
  try {
    pipeline::runMosaicJob(framesOf(s), namesOf(s), o, JobContext());
    FAIL() << "a 1 MiB budget was enough";
  } catch (const BudgetError& e) {
    EXPECT_NE(std::string(e.what()).find("mosaic of 6 frames"), std::string::npos) << e.what();
  }
  o.memory_budget = -1;
  EXPECT_THROW(o.Check(), OptionError);
}

TEST(MemoryBudget, DefaultFollowsTheMachineAndFormatsReadably) {
  const std::int64_t ram = physicalMemoryBytes();
  EXPECT_GT(ram, 0);
  EXPECT_EQ(defaultMemoryBudget(), std::max<std::int64_t>(std::int64_t(1) << 30, ram / 2));
  EXPECT_EQ(resolveMemoryBudget(123), 123);
  EXPECT_EQ(resolveMemoryBudget(0), defaultMemoryBudget());
  EXPECT_EQ(formatBytes(1536.0 * 1024 * 1024), "1.5 GiB");
  EXPECT_EQ(formatBytes(512), "512 B");
  EXPECT_NO_THROW(checkBudget(100.0, 100, "x", "y"));
  EXPECT_THROW(checkBudget(101.0, 100, "x", "y"), BudgetError);
  EXPECT_THROW(checkBudget(-1.0, 100, "x", "y"), BudgetError);  // an overflowed estimate
  EXPECT_GT(peakResidentBytes(), 0);
  EXPECT_GE(peakResidentBytes(), residentBytes() / 2);
}

}  // namespace
