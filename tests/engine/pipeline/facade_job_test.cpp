// The ch. 6 job (engine/pipeline/facade_job) and the rectified frame it works in
// (engine/semantics/frame), on synthetic facades with ground truth.
#include <gtest/gtest.h>

#include <cstdio>
#include <stop_token>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/pipeline/facade_job.h"
#include "engine/semantics/frame.h"
#include "engine/synth/facade_scene.h"

namespace fl::pipeline {
namespace {

namespace sem = fl::semantics;

double maskIou(const cv::Mat& a, const cv::Mat& b) {
  const double i = cv::countNonZero((a != 0) & (b != 0)), u = cv::countNonZero((a != 0) | (b != 0));
  return u > 0 ? i / u : 1.0;
}

double rectIou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double i = (a & b).area();
  return i / (a.area() + b.area() - i);
}

synth::FacadeScene scene(double perspective, int occluders, std::uint64_t seed) {
  synth::FacadeSceneOptions so;
  so.perspective_deg = perspective;
  so.occluders = occluders;
  so.seed = seed;
  return synth::generateFacadeScene(so);
}

geometry::Rectification trueRectification(const synth::FacadeScene& s) {
  geometry::Rectification r;
  r.H = s.rectify;
  r.size = s.rectified_size;
  r.method = "manual";
  return r;
}

std::vector<sem::Quad> quads(const synth::FacadeScene& s) {
  std::vector<sem::Quad> q;
  for (const auto& w : s.windows) q.push_back(w.corners);
  return q;
}

// The frame of a perspective photo under its true rectification: window boxes are the true
// rectified frames, quads and masks map back to the image.
TEST(SemanticsFrame, MapsWindowsAndMasksBetweenImageAndRectifiedFrame) {
  const auto s = scene(25, 0, 3);
  const sem::SemanticsFrame f = sem::semanticsFrame(s.image, quads(s), trueRectification(s));
  ASSERT_TRUE(f.rectified());
  EXPECT_EQ(f.image.size(), s.rectified_size);
  ASSERT_EQ(f.boxes.size(), s.windows.size());
  for (std::size_t i = 0; i < f.boxes.size(); ++i) {
    EXPECT_GT(rectIou(f.boxes[i], s.windows[static_cast<std::size_t>(f.source[i])].rectified), 0.9) << i;
    const sem::Quad back = sem::quadToImage(sem::quadToFrame(s.windows[i].corners, f), f);
    for (std::size_t c = 0; c < 4; ++c) EXPECT_LT(cv::norm(back[c] - s.windows[i].corners[c]), 1e-6);
  }
  // The wall mask survives the round trip (nearest neighbour both ways) up to its edges.
  const cv::Mat round = sem::maskToImage(sem::maskToFrame(s.wall_mask, f), f);
  EXPECT_EQ(round.size(), s.image.size());
  EXPECT_GT(maskIou(round, s.wall_mask), 0.95);
  // A frame rectangle comes back as the image box around its quad, clipped to the image.
  const cv::Rect r = sem::rectToImage(cv::Rect(f.boxes[0]), f);
  const cv::Rect2d q = sem::boundingBox(s.windows[static_cast<std::size_t>(f.source[0])].corners);
  EXPECT_GT(rectIou(cv::Rect2d(r), q), 0.85);
  // Without a rectification the frame is the image.
  const sem::SemanticsFrame g = sem::semanticsFrame(s.image, quads(s), std::nullopt);
  EXPECT_FALSE(g.rectified());
  EXPECT_EQ(g.image.data, s.image.data);
  EXPECT_EQ(sem::maskToImage(s.wall_mask, g).data, s.wall_mask.data);
}

// Given windows with one left out: the job segments the wall, completes the lattice (the
// missing window is inferred where it truly is), parses and scrubs, in the rectified frame.
TEST(FacadeJob, CompletesAndScrubsInTheRectifiedFrame) {
  const auto s = scene(20, 1, 5);
  FacadeJobInput in;
  in.image = s.image;
  in.windows = quads(s);
  const sem::Quad hidden = in.windows[7];
  in.windows.erase(in.windows.begin() + 7);
  in.rectification = trueRectification(s);
  FacadeJobOptions o;
  o.discover = false;
  o.parse = false;  // covered by the CLI test; keeps this one short
  const FacadeJobResult r = runFacadeJob(in, o);
  for (const char* st : {"segment", "complete", "scrub"}) {
    ASSERT_NE(r.stage(st), nullptr) << st;
    EXPECT_TRUE(r.stage(st)->ran) << st << ": " << r.stage(st)->skipped;
  }
  EXPECT_TRUE(r.skippedJson().empty());
  EXPECT_TRUE(r.warnings.empty());
  EXPECT_EQ(r.wall_mask.size(), s.image.size());
  EXPECT_GT(maskIou(r.wall_mask, s.wall_mask & (s.occluder_mask == 0)), 0.8);
  ASSERT_TRUE(r.completed);
  ASSERT_EQ(r.all_windows.size(), r.completion.windows.size());
  int found = 0;
  for (std::size_t k = 0; k < r.all_windows.size(); ++k)
    if (r.all_source[k] < 0 && rectIou(sem::boundingBox(r.all_windows[k]), sem::boundingBox(hidden)) > 0.6) ++found;
  EXPECT_EQ(found, 1);
  EXPECT_TRUE(r.scrubbed);
  EXPECT_FALSE(r.scrub_wall_tiles);
  EXPECT_EQ(r.scrub.clean.size(), s.rectified_size);  // the texture is the rectified one
  // Same seed, same result.
  const FacadeJobResult again = runFacadeJob(in, o);
  EXPECT_EQ(cv::norm(r.scrub.clean, again.scrub.clean, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::countNonZero(r.wall_mask != again.wall_mask), 0);
}

// A photo without a lattice is not refused: the stages that need one are skipped with their
// reason, the wall is segmented from the image centre, the extent is scrubbed as a plain wall.
TEST(FacadeJob, NoLatticeSkipsStagesButSegmentsAndScrubs) {
  cv::Mat wall(420, 560, CV_8UC3, cv::Scalar(150, 170, 190));
  cv::Mat noise(wall.size(), CV_8UC3);
  cv::RNG rng(1);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 6);
  wall += noise;
  cv::Mat withSign = wall.clone();
  cv::rectangle(withSign, cv::Rect(250, 180, 40, 30), cv::Scalar(30, 40, 220), cv::FILLED);  // a small sign
  cv::rectangle(withSign, cv::Rect(0, 0, wall.cols, 40), cv::Scalar(230, 200, 120), cv::FILLED);  // sky
  FacadeJobInput in;
  in.image = withSign;
  const FacadeJobResult r = runFacadeJob(in, FacadeJobOptions());
  ASSERT_NE(r.stage("lattice"), nullptr);
  EXPECT_LT(r.windows.size(), 2u);
  EXPECT_FALSE(r.completed);
  EXPECT_FALSE(r.parsed);
  const nlohmann::json skipped = r.skippedJson();
  ASSERT_EQ(skipped.size(), 2u) << skipped.dump();
  EXPECT_EQ(skipped[0]["stage"], "complete");
  EXPECT_EQ(skipped[1]["stage"], "parse");
  EXPECT_NE(skipped[0]["reason"].get<std::string>().find("window"), std::string::npos);
  EXPECT_FALSE(r.warnings.empty());
  ASSERT_TRUE(r.have_wall);
  EXPECT_TRUE(r.wall.centre_seed);
  cv::Mat truth = cv::Mat::zeros(wall.size(), CV_8U);
  truth(cv::Rect(0, 40, wall.cols, wall.rows - 40)).setTo(255);
  truth(cv::Rect(250, 180, 40, 30)).setTo(0);
  EXPECT_GT(maskIou(r.wall_mask, truth), 0.85);
  EXPECT_LT(r.extent.y, 60);
  EXPECT_GT(r.extent.y, 20);  // the sky is not facade
  ASSERT_TRUE(r.scrubbed);
  EXPECT_TRUE(r.scrub_wall_tiles);
  // The sign is an outlier of the plain-wall tiles and is painted over with wall.
  EXPECT_GT(cv::countNonZero(r.scrub.outliers(cv::Rect(250, 180, 40, 30))), 40 * 30 / 2);
  const cv::Scalar before = cv::mean(withSign(cv::Rect(255, 185, 30, 20)));
  const cv::Scalar after = cv::mean(r.scrub.clean(cv::Rect(255, 185, 30, 20)));
  const cv::Scalar plaster = cv::mean(wall(cv::Rect(255, 185, 30, 20)));
  EXPECT_LT(cv::norm(after - plaster), 0.3 * cv::norm(before - plaster));
  // Strict (the single-step commands): the stage that cannot run is the error.
  FacadeJobOptions strict;
  strict.strict = true;
  EXPECT_THROW(runFacadeJob(in, strict), InputError);
}

TEST(FacadeJob, CancelAndBadInput) {
  const auto s = scene(0, 0, 3);
  FacadeJobInput in;
  in.image = s.image;
  std::stop_source stop;
  stop.request_stop();
  EXPECT_THROW(runFacadeJob(in, FacadeJobOptions(), JobContext({}, stop.get_token())), Cancelled);
  EXPECT_THROW(runFacadeJob(FacadeJobInput(), FacadeJobOptions()), InputError);
  in.wall_mask = cv::Mat(3, 3, CV_8U);
  EXPECT_THROW(runFacadeJob(in, FacadeJobOptions()), InputError);
  FacadeJobOptions o;
  o.wall_tiles_across = -1;
  EXPECT_THROW(o.Check(), OptionError);
  o = FacadeJobOptions();
  o.wall.max_components = 0;
  EXPECT_THROW(o.Check(), OptionError);
}

}  // namespace
}  // namespace fl::pipeline
