// Synthetic sequence: determinism, ground-truth consistency (frames warped by the true
// homographies match the true facade outside occluder masks), occlusion categories.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/job.h"
#include "engine/core/rng.h"
#include "engine/synth/sequence.h"
#include "tests/engine/synth/synth_test_util.h"

namespace fl::synth {
namespace {

const SyntheticSequence& defaultSequence() {
  static const SyntheticSequence seq = [] {
    SequenceOptions o;
    o.seed = 7;
    return generateSequence(o);
  }();
  return seq;
}

using test::identical;

TEST(SynthSequence, ShapesAndReferenceFrame) {
  const auto& s = defaultSequence();
  ASSERT_EQ(s.frames.size(), 18u);
  EXPECT_EQ(s.reference, 8);  // ceil(18/2) - 1
  for (const auto& f : s.frames) {
    EXPECT_EQ(f.image.size(), cv::Size(360, 240));
    EXPECT_EQ(f.image.type(), CV_8UC3);
    EXPECT_EQ(f.occluder_mask.type(), CV_8U);
  }
  // The reference frame maps to the mosaic by the pure offset translation.
  const auto& H = s.frames[8].to_mosaic;
  EXPECT_NEAR(H(0, 2), s.offset.x, 1e-6);
  EXPECT_NEAR(H(1, 2), s.offset.y, 1e-6);
  EXPECT_NEAR(H(0, 0), 1.0, 1e-9);
  EXPECT_NEAR(H(2, 0), 0.0, 1e-12);
  // Every frame's footprint lies inside the mosaic.
  for (const auto& f : s.frames) {
    const cv::Rect2d b = geometry::mappedBounds(f.to_mosaic, f.image.size());
    EXPECT_GE(b.x, -1e-6);
    EXPECT_GE(b.y, -1e-6);
    EXPECT_LE(b.x + b.width, s.mosaic_size.width + 1e-6);
    EXPECT_LE(b.y + b.height, s.mosaic_size.height + 1e-6);
  }
  // Camera translates: the mosaic is much wider than one frame.
  EXPECT_GT(s.mosaic_size.width, 2 * 360);
  EXPECT_EQ(s.facade.size(), s.mosaic_size);
}

TEST(SynthSequence, Deterministic) {
  SequenceOptions o;
  o.frames = 5;
  o.seed = 11;
  const auto [a, b, c] = test::twiceThenNextSeed(o, [](const SequenceOptions& x) { return generateSequence(x); });
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (std::size_t i = 0; i < a.frames.size(); ++i) {
    EXPECT_TRUE(identical(a.frames[i].image, b.frames[i].image)) << i;
    EXPECT_TRUE(identical(a.frames[i].occluder_mask, b.frames[i].occluder_mask)) << i;
    EXPECT_EQ(geometry::toArray(a.frames[i].to_mosaic), geometry::toArray(b.frames[i].to_mosaic));
  }
  EXPECT_TRUE(identical(a.facade, b.facade));
  EXPECT_EQ(sequenceTruthJson(a).dump(), sequenceTruthJson(b).dump());
  EXPECT_FALSE(identical(a.frames[0].image, c.frames[0].image));
}

TEST(SynthSequence, FramesWarpedByTruthMatchFacadeOutsideOccluders) {
  const auto& s = defaultSequence();
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7));
  cv::Mat truthF;
  s.facade.convertTo(truthF, CV_32FC3);
  for (std::size_t t = 0; t < s.frames.size(); ++t) {
    const auto& f = s.frames[t];
    cv::Mat img;
    f.image.convertTo(img, CV_32FC3);
    std::vector<cv::Mat> ch;
    cv::split(img, ch);
    for (int c = 0; c < 3; ++c) ch[static_cast<std::size_t>(c)] /= f.gain[c];
    cv::merge(ch, img);
    cv::Mat warped, inside, occl, maskD;
    cv::warpPerspective(img, warped, cv::Mat(f.to_mosaic), s.mosaic_size, cv::INTER_LINEAR);
    cv::warpPerspective(cv::Mat(f.image.size(), CV_8U, cv::Scalar(255)), inside,
                        cv::Mat(f.to_mosaic), s.mosaic_size, cv::INTER_NEAREST);
    cv::erode(inside, inside, kernel);
    cv::dilate(f.occluder_mask, maskD, kernel);
    cv::warpPerspective(maskD, occl, cv::Mat(f.to_mosaic), s.mosaic_size, cv::INTER_NEAREST);
    const cv::Mat valid = (inside > 0) & (occl == 0);
    ASSERT_GT(cv::countNonZero(valid), 20000) << "frame " << t;
    cv::Mat diff;
    cv::absdiff(warped, truthF, diff);
    const cv::Scalar m = cv::mean(diff, valid);
    const double mae = (m[0] + m[1] + m[2]) / 3.0;
    EXPECT_LT(mae, 3.0) << "frame " << t;
    // Inside the occluder masks the frame does NOT show the facade (occluders are real).
    cv::Mat occlCore;
    cv::erode(f.occluder_mask, occlCore, kernel);
    cv::warpPerspective(occlCore, occl, cv::Mat(f.to_mosaic), s.mosaic_size, cv::INTER_NEAREST);
    const cv::Mat hidden = (inside > 0) & (occl > 0);
    if (cv::countNonZero(hidden) > 500) {
      const cv::Scalar mo = cv::mean(diff, hidden);
      EXPECT_GT((mo[0] + mo[1] + mo[2]) / 3.0, 10.0) << "frame " << t;
    }
  }
}

TEST(SynthSequence, OcclusionCountMatchesFrameMasks) {
  const auto& s = defaultSequence();
  // Independent per-pixel recount at random mosaic pixels.
  Rng rng(3);
  std::vector<geometry::Homography> inv;
  for (const auto& f : s.frames) inv.push_back(f.to_mosaic.inv());
  int mismatches = 0;
  const int samples = 3000;
  for (int i = 0; i < samples; ++i) {
    const int x = rng.uniformInt(0, s.mosaic_size.width - 1);
    const int y = rng.uniformInt(0, s.mosaic_size.height - 1);
    int cover = 0, seen = 0;
    for (std::size_t t = 0; t < s.frames.size(); ++t) {
      const cv::Point2d q = geometry::mapPoint(inv[t], {double(x), double(y)});
      const int u = static_cast<int>(std::lround(q.x)), v = static_cast<int>(std::lround(q.y));
      if (u < 0 || v < 0 || u >= 360 || v >= 240) continue;
      ++cover;
      if (s.frames[t].occluder_mask.at<std::uint8_t>(v, u) == 0) ++seen;
    }
    if (cover != s.coverage.at<std::uint8_t>(y, x) || seen != s.occlusion_count.at<std::uint8_t>(y, x))
      ++mismatches;
  }
  EXPECT_LT(mismatches, samples / 100);  // rounding at exact half-pixels may differ
  EXPECT_EQ(cv::countNonZero(s.occlusion_count > s.coverage), 0);
  // Outside every footprint the truth facade is black.
  cv::Mat outside = s.coverage == 0;
  cv::Mat gray;
  cv::cvtColor(s.facade, gray, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero(gray & outside), 0);
}

TEST(SynthSequence, HasMinorityMajorityAndUnanimousOcclusion) {
  const auto& st = defaultSequence().stats;
  EXPECT_GT(st.minority, 0.05);
  EXPECT_GT(st.majority, 0.003);
  EXPECT_GT(st.unanimous, 0.003);
  EXPECT_GT(st.clean, 0.4);
  EXPECT_NEAR(st.clean + st.minority + st.majority + st.unanimous, 1.0, 1e-9);
}

TEST(SynthSequence, FramesHaveFeaturesForRegistration) {
  // The facade must be textured enough for feature-based registration (§4.1.1).
  const auto& s = defaultSequence();
  auto orb = cv::ORB::create(1000);
  for (std::size_t t : {std::size_t{0}, std::size_t{8}, std::size_t{17}}) {
    cv::Mat gray;
    cv::cvtColor(s.frames[t].image, gray, cv::COLOR_BGR2GRAY);
    std::vector<cv::KeyPoint> kp;
    orb->detect(gray, kp);
    EXPECT_GT(kp.size(), 300u) << "frame " << t;
  }
}

TEST(SynthSequence, CancelledJobThrows) {
  std::stop_source stop;
  stop.request_stop();
  const JobContext ctx(JobSinks{}, stop.get_token());
  EXPECT_THROW(generateSequence(SequenceOptions(), ctx), Cancelled);
}

TEST(SynthSequence, ReportsProgress) {
  double last = -1;
  int calls = 0;
  JobSinks sinks;
  sinks.progress = [&](double f, const std::string&) {
    EXPECT_GE(f, last - 1e-12);
    last = f;
    ++calls;
  };
  SequenceOptions o;
  o.frames = 3;
  generateSequence(o, JobContext(sinks, std::stop_token()));
  EXPECT_GT(calls, 3);
  EXPECT_DOUBLE_EQ(last, 1.0);
}

TEST(SynthSequence, RejectsBadOptions) {
  SequenceOptions o;
  o.frames = 1;
  EXPECT_THROW(o.Check(), OptionError);
  o = SequenceOptions();
  o.width = 10;
  EXPECT_THROW(generateSequence(o), OptionError);
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(SynthSequence, WritesByteIdenticalFilesForTheSameSeed) {
  SequenceOptions o;
  o.frames = 3;
  const auto dir = std::filesystem::temp_directory_path() / "fl_synth_seq_test";
  std::filesystem::remove_all(dir);
  for (const char* run : {"a", "b"}) {
    std::filesystem::create_directories(dir / run);
    writeSequence(generateSequence(o), dir / run);
  }
  for (const char* p : {"frames/frame_000.png", "frames/frame_002.png", "truth/facade.png",
                        "truth/homographies.json", "truth/occlusion_count.png",
                        "truth/coverage.png", "truth/frame_masks/frame_001.png"}) {
    ASSERT_TRUE(std::filesystem::exists(dir / "a" / p)) << p;
    EXPECT_EQ(slurp(dir / "a" / p), slurp(dir / "b" / p)) << p;
  }
  const auto j = nlohmann::json::parse(slurp(dir / "a" / "truth/homographies.json"));
  EXPECT_EQ(j["reference"], 1);
  EXPECT_EQ(j["frames"].size(), 3u);
  EXPECT_EQ(j["frames"][0]["H"].size(), 9u);
  EXPECT_EQ(j["frames"][0]["name"], "frame_000.png");
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace fl::synth
