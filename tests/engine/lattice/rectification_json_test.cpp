// lattice.json's "rectification" read back (rectification_json.h): the inverse of
// rectificationJson for what chapter 6 needs (H, size, method, metric), clear errors otherwise.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/core/error.h"
#include "engine/geometry/homography.h"
#include "engine/lattice/lattice.h"
#include "engine/lattice/rectification_json.h"

namespace fl::lattice {
namespace {

geometry::Rectification sample() {
  geometry::Rectification r;
  r.H = geometry::Homography(1.1, 0.05, -12.0, 0.02, 0.95, 4.0, 1e-4, -2e-4, 1.0);
  r.size = {640, 480};
  r.method = "manual";
  r.metric = true;
  r.focal_px = 812.5;
  r.segments = 37;
  return r;
}

TEST(RectificationJson, RoundTripsWhatChapter6Uses) {
  const geometry::Rectification r = sample();
  const geometry::Rectification back = rectificationFromJson(rectificationJson(r), "lattice.json.rectification");
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(back.H(i, k), r.H(i, k));
  EXPECT_EQ(back.size, r.size);
  EXPECT_EQ(back.method, "manual");
  EXPECT_TRUE(back.metric);
  EXPECT_DOUBLE_EQ(back.focal_px, 812.5);
  EXPECT_EQ(back.segments, 37);
  // The same points map to the same place.
  const cv::Point2d p = geometry::mapPoint(back.H, {100, 200}), q = geometry::mapPoint(r.H, {100, 200});
  EXPECT_NEAR(p.x, q.x, 1e-12);
  EXPECT_NEAR(p.y, q.y, 1e-12);
}

TEST(RectificationJson, LatticeMemberAbsentOrNullIsNone) {
  EXPECT_FALSE(latticeRectification(nlohmann::json::object(), "l").has_value());
  EXPECT_FALSE(latticeRectification({{"rectification", nullptr}}, "l").has_value());
  EXPECT_FALSE(latticeRectification(nlohmann::json::array(), "l").has_value());
  const auto r = latticeRectification({{"rectification", rectificationJson(sample())}}, "l");
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->size, cv::Size(640, 480));
}

TEST(RectificationJson, BadInputNamesTheMember) {
  auto where = [](const nlohmann::json& j) {
    try {
      rectificationFromJson(j, "lat.rectification");
    } catch (const InputError& e) {
      return e.where();
    }
    return std::string("no error");
  };
  nlohmann::json good = rectificationJson(sample());
  EXPECT_EQ(where(nlohmann::json::object()), "lat.rectification.H");
  nlohmann::json j = good;
  j["H"] = {1, 2, 3};
  EXPECT_EQ(where(j), "lat.rectification.H");
  j = good;
  j["H"][4] = "x";
  EXPECT_EQ(where(j), "lat.rectification.H");
  j = good;
  j["H"] = {0, 0, 0, 0, 0, 0, 0, 0, 0};  // singular
  EXPECT_EQ(where(j), "lat.rectification.H");
  j = good;
  j.erase("size");
  EXPECT_EQ(where(j), "lat.rectification.size");
  j = good;
  j["size"] = {-5, 100};
  EXPECT_EQ(where(j), "lat.rectification.size");
  j = good;
  j["metric"] = "yes";
  EXPECT_EQ(where(j), "lat.rectification.metric");
  j = good;
  j["focal_px"] = "far";
  EXPECT_EQ(where(j), "lat.rectification.focal_px");
  EXPECT_EQ(where(good), "no error");
}

}  // namespace
}  // namespace fl::lattice
