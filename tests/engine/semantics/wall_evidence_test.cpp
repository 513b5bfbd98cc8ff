// The learned wall prior (wall_evidence.h): trained on a few synthetic facades, it must find the
// wall of another one; save/load and seeds reproduce it; bad input is a clear error.
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/lattice/window_evidence.h"
#include "engine/semantics/wall_evidence.h"
#include "engine/synth/facade_scene.h"
#include "tests/engine/semantics/semantics_fixture.h"
#include "tests/engine/probability_map_check.h"

namespace fl::semantics {
namespace {

using testing::iou;

synth::FacadeScene facade(std::uint64_t seed) {
  synth::FacadeSceneOptions so;
  so.seed = seed;
  so.occluders = 1;
  return synth::generateFacadeScene(so);
}

WallEvidenceOptions small() {
  WallEvidenceOptions o;
  o.long_side = 96;
  o.samples_per_image = 400;
  o.trees = 8;
  o.max_depth = 8;
  return o;
}

TEST(WallEvidence, LearnsTheWallOfSyntheticFacades) {
  std::vector<WallTrainingImage> train;
  for (std::uint64_t seed : {3u, 4u, 5u, 6u}) {
    const auto s = facade(seed);
    train.push_back({s.image, s.wall_mask & (s.occluder_mask == 0), {}});
  }
  const WallEvidence m = WallEvidence::train(train, small());
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m.samples(), 4 * 400);
  const auto test = facade(9);
  const cv::Mat p = m.predict(test.image);
  ASSERT_NO_FATAL_FAILURE(fl::test::checkProbabilityMap(p, test.image.size()));
  const cv::Mat truth = test.wall_mask & (test.occluder_mask == 0);
  const double v = iou(p >= 0.5, truth);
  std::printf("[ evidence ] held-out synthetic facade: IoU(prior >= 0.5, wall) %.3f\n", v);
  EXPECT_GT(v, 0.7);
  // Same seed, same model; save/load gives the same prediction.
  const WallEvidence again = WallEvidence::train(train, small());
  EXPECT_EQ(cv::norm(again.predict(test.image), p, cv::NORM_INF), 0.0);
  const auto file = std::filesystem::temp_directory_path() / "facadelab_wall_evidence_test.yml.gz";
  m.save(file);
  const WallEvidence loaded = WallEvidence::load(file);
  EXPECT_LT(cv::norm(loaded.predict(test.image), p, cv::NORM_INF), 1e-5);
  std::filesystem::remove(file);
}

TEST(WallEvidence, BadInputIsAClearError) {
  const auto s = facade(3);
  EXPECT_THROW(WallEvidence::train({}, small()), InputError);
  EXPECT_THROW(WallEvidence::train({{s.image, cv::Mat(3, 3, CV_8U), {}}}, small()), InputError);
  EXPECT_THROW(WallEvidence::train({{s.image, s.wall_mask, cv::Mat::zeros(s.image.size(), CV_8U)}}, small()),
               InputError);  // nothing labelled
  WallEvidenceOptions big = small();
  big.samples_per_image = 100000;
  EXPECT_THROW(WallEvidence::train(std::vector<WallTrainingImage>(21, {s.image, s.wall_mask, {}}), big),
               InputError);  // over the sample budget
  WallEvidenceOptions bad = small();
  bad.trees = 0;
  EXPECT_THROW(bad.Check(), OptionError);
  const auto junk = std::filesystem::temp_directory_path() / "facadelab_not_a_model.yml";
  { std::ofstream(junk) << "%YAML:1.0\nfoo: 1\n"; }
  EXPECT_THROW(WallEvidence::load(junk), InputError);
  EXPECT_THROW(WallEvidence::load("/nonexistent/model.yml.gz"), InputError);
  std::filesystem::remove(junk);
  EXPECT_THROW(WallEvidence().predict(s.image), InputError);
}

// The shipped wall net (resources/models/wall.onnx, scripts/train_wall.py) runs through OpenCV
// dnn: a probability map of the image's size, the same twice, higher on the wall than off it on
// a synthetic facade it never saw (trained on real photos only).
// The wall prior is the net's one pass at kWallNetSide, resized to the image: the window
// evidence's finer second pass (WindowEvidenceOptions::fine_scale, triggered by small or few
// window hypotheses) must not run on a wall map (on real photos it did: Paris 14 0.669 -> 0.629).
// With the mirror pass (the default) the map is the mean of that pass and the mirrored photo's.
TEST(WallEvidence, WallNetIsOnePassAtItsTrainingScale) {
  const std::filesystem::path path = std::filesystem::path(FACADELAB_SOURCE_DIR) / "resources/models/wall.onnx";
  WallEvidence net = WallEvidence::load(path);
  EXPECT_TRUE(net.mirrorPass());
  net.setMirrorPass(false);
  synth::FacadeSceneOptions so;
  so.seed = 3;
  so.rows = 1, so.cols = 2;
  const auto s = synth::generateFacadeScene(so);
  const cv::Mat p = net.predict(s.image);
  lattice::WindowEvidenceOptions one;
  one.work_side = kWallNetSide;
  one.fine_scale = 1.0;
  cv::Mat expect;
  const auto model = lattice::WindowModel::load(path);
  const lattice::WindowHeatmap h = model->heatmap(s.image, one);
  cv::resize(h.heat, expect, s.image.size(), 0, 0, cv::INTER_LINEAR);
  cv::min(cv::max(expect, 0.0), 1.0, expect);
  EXPECT_LT(cv::norm(p, expect, cv::NORM_INF), 1e-6);

  net.setMirrorPass(true);
  cv::Mat mirrored, back, mean;
  cv::flip(s.image, mirrored, 1);
  cv::flip(model->heatmap(mirrored, one).heat, back, 1);
  cv::resize(0.5 * (h.heat + back), mean, s.image.size(), 0, 0, cv::INTER_LINEAR);
  cv::min(cv::max(mean, 0.0), 1.0, mean);
  EXPECT_LT(cv::norm(net.predict(s.image), mean, cv::NORM_INF), 1e-6);
  // a mirrored photo gets the mirrored map
  cv::Mat flippedMap;
  cv::flip(net.predict(mirrored), flippedMap, 1);
  EXPECT_LT(cv::norm(net.predict(s.image), flippedMap, cv::NORM_INF), 1e-4);
}

TEST(WallEvidence, ShippedWallNetGivesAProbabilityMap) {
  const std::filesystem::path path = std::filesystem::path(FACADELAB_SOURCE_DIR) / "resources/models/wall.onnx";
  ASSERT_TRUE(std::filesystem::exists(path)) << "wall.onnx is part of the source tree";
  const WallEvidence net = WallEvidence::load(path);
  ASSERT_FALSE(net.empty());
  EXPECT_TRUE(net.isNet());
  const auto s = facade(5);
  const cv::Mat p = net.predict(s.image);
  ASSERT_NO_FATAL_FAILURE(fl::test::checkProbabilityMap(p, s.image.size()));
  EXPECT_EQ(cv::norm(p, net.predict(s.image), cv::NORM_INF), 0.0);
  const double onWall = cv::mean(p, s.wall_mask)[0], offWall = cv::mean(p, ~s.wall_mask)[0];
  std::printf("[ wall net ] synthetic facade: mean P(wall) %.3f on the wall, %.3f off it\n", onWall, offWall);
  EXPECT_GT(onWall, offWall);
  cv::Mat grey;
  cv::cvtColor(s.image, grey, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(net.predict(grey).size(), s.image.size());
  EXPECT_THROW(net.save(std::filesystem::temp_directory_path() / "facadelab_wall_net.yml"), InputError);
  EXPECT_THROW(WallEvidence::load("/nonexistent/wall.onnx"), InputError);
}

}  // namespace
}  // namespace fl::semantics
