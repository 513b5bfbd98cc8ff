// Tests of engine/core and engine/geometry basics.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <stdexcept>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/core/image_metrics.h"
#include "engine/core/job.h"
#include "engine/core/rng.h"
#include "engine/geometry/homography.h"
#include "engine/geometry/polygon.h"

namespace fs = std::filesystem;

namespace {

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("facadelab_core_test_" + name + "_" +
                                                  std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

}  // namespace

TEST(Error, MessageNamesWhere) {
  const fl::InputError e("frames/frame_007.png", "frame 7 is 640x480 but frame 0 is 320x240");
  EXPECT_EQ(std::string(e.what()),
            "frames/frame_007.png: frame 7 is 640x480 but frame 0 is 320x240");
  EXPECT_EQ(e.where(), "frames/frame_007.png");
  EXPECT_THROW(fl::require(false, "threshold", "must be positive"), fl::OptionError);
  try {
    fl::require(false, "threshold", "must be positive");
  } catch (const fl::OptionError& err) {
    EXPECT_EQ(std::string(err.what()), "threshold: must be positive");
  }
  EXPECT_NO_THROW(fl::require(true, "x", "never"));
}

TEST(Rng, SameSeedSameStreamDifferentSeedDifferent) {
  fl::Rng a(42), b(42), c(43);
  std::vector<double> va, vb, vc;
  for (int i = 0; i < 100; ++i) {
    va.push_back(a.normal());
    vb.push_back(b.normal());
    vc.push_back(c.normal());
  }
  EXPECT_EQ(va, vb);
  EXPECT_NE(va, vc);
}

TEST(Rng, DistributionsHaveTheirMoments) {
  fl::Rng r(7);
  const int n = 200000;
  double su = 0, sn = 0, sn2 = 0;
  int lo = 0, hi = 0;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    su += u;
    const double g = r.normal(2.0, 3.0);
    sn += g;
    sn2 += g * g;
    const int k = r.uniformInt(-2, 2);
    ASSERT_GE(k, -2);
    ASSERT_LE(k, 2);
    lo += k == -2;
    hi += k == 2;
  }
  EXPECT_NEAR(su / n, 0.5, 0.005);
  const double mean = sn / n;
  EXPECT_NEAR(mean, 2.0, 0.03);
  EXPECT_NEAR(std::sqrt(sn2 / n - mean * mean), 3.0, 0.03);
  EXPECT_NEAR(double(lo) / n, 0.2, 0.01);
  EXPECT_NEAR(double(hi) / n, 0.2, 0.01);
  std::vector<double> w = {0.0, 1.0, 3.0};
  int counts[3] = {0, 0, 0};
  for (int i = 0; i < 40000; ++i) counts[r.categorical(w)]++;
  EXPECT_EQ(counts[0], 0);
  EXPECT_NEAR(counts[2] / 40000.0, 0.75, 0.01);
}

TEST(Rng, SplitGivesDistinctSeeds) {
  fl::Rng r(1);
  std::set<std::uint64_t> seeds;
  for (int i = 0; i < 1000; ++i) seeds.insert(r.split());
  EXPECT_EQ(seeds.size(), 1000u);
}

TEST(JobContext, ProgressMapsSubRangesAndReportsStage) {
  std::vector<std::pair<double, std::string>> seen;
  fl::JobSinks sinks;
  sinks.progress = [&](double f, const std::string& s) { seen.emplace_back(f, s); };
  std::stop_source stop;
  fl::JobContext ctx(sinks, stop.get_token());
  ctx.setProgress(0.0, "matching");
  const fl::JobContext half = ctx.sub(0.5, 1.0);
  half.setProgress(0.5, "median");
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_DOUBLE_EQ(seen[1].first, 0.75);
  EXPECT_EQ(seen[1].second, "median");
  const fl::JobContext quarter = half.sub(0.0, 0.5);
  quarter.setProgress(1.0);
  EXPECT_DOUBLE_EQ(seen.back().first, 0.75);
  EXPECT_EQ(ctx.lastStage(), "median");
  half.setProgress(2.0);  // clamped
  EXPECT_DOUBLE_EQ(seen.back().first, 1.0);
}

TEST(JobContext, StopTokenCancelsAcrossThreads) {
  std::stop_source stop;
  fl::JobContext ctx({}, stop.get_token());
  std::atomic<bool> cancelled{false};
  std::thread worker([&] {
    try {
      for (;;) {
        ctx.throwIfCancelled();
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    } catch (const fl::Cancelled&) {
      cancelled = true;
    }
  });
  EXPECT_FALSE(ctx.sub(0, 0.5).stopRequested());
  stop.request_stop();
  worker.join();
  EXPECT_TRUE(cancelled);
  EXPECT_TRUE(ctx.sub(0.2, 0.3).stopRequested());
  fl::JobContext unstoppable;
  EXPECT_NO_THROW(unstoppable.throwIfCancelled());
}

TEST(JobContext, PreviewAndLogReachSinks) {
  int previews = 0;
  std::string lastLog;
  fl::JobSinks sinks;
  sinks.preview = [&](const cv::Mat& m, const std::string& label) {
    previews += m.rows == 4 && label == "median";
  };
  sinks.log = [&](fl::LogLevel, const std::string& m) { lastLog = m; };
  fl::JobContext ctx(sinks, std::stop_token{});
  ctx.publishPreview(cv::Mat(4, 4, CV_8UC3, cv::Scalar::all(0)), "median");
  ctx.publishPreview(cv::Mat(), "empty is ignored");
  ctx.warn("frame 3 has few features");
  EXPECT_EQ(previews, 1);
  EXPECT_EQ(lastLog, "frame 3 has few features");
}

TEST(AtomicFile, ReplacesContentAndKeepsBackup) {
  const fs::path d = freshDir("atomic");
  const fs::path f = d / "project.facadelab";
  fl::atomicWriteFile(f, "first");
  EXPECT_EQ(readAll(f), "first");
  fl::atomicWriteFile(f, "second", /*keepBackup=*/true);
  EXPECT_EQ(readAll(f), "second");
  EXPECT_EQ(readAll(d / "project.facadelab~"), "first");
  // No temp files left behind.
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(d)) ++entries;
  EXPECT_EQ(entries, 2);
  fs::remove_all(d);
}

TEST(AtomicFile, FailureLeavesOldFileAndNamesPath) {
  const fs::path d = freshDir("atomic_fail");
  const fs::path f = d / "sub" / "x.json";
  fl::atomicWriteFile(f, "old");
  // A directory where the file's temp would go cannot be written once made read-only; when
  // running as root permissions are not enforced, so use a path whose parent is a file.
  const fs::path bad = f / "child.json";
  try {
    fl::atomicWriteFile(bad, "new");
    FAIL() << "expected an error";
  } catch (const fl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("child.json"), std::string::npos) << e.what();
  }
  EXPECT_EQ(readAll(f), "old");
  fs::remove_all(d);
}

TEST(StagedDirectory, CommitMovesFilesAbandonLeavesNothing) {
  const fs::path d = freshDir("staged");
  const fs::path out = d / "out";
  {
    fl::StagedDirectory staged(out);
    std::ofstream(staged.tempPath() / "median.png") << "x";
    // destroyed without commit: nothing appears
  }
  EXPECT_FALSE(fs::exists(out));
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(d)) ++entries;
  EXPECT_EQ(entries, 0);
  {
    fl::StagedDirectory staged(out);
    std::ofstream(staged.tempPath() / "median.png") << "v1";
    staged.commit();
  }
  EXPECT_EQ(readAll(out / "median.png"), "v1");
  std::ofstream(out / "keep.txt") << "user file";
  {
    fl::StagedDirectory staged(out);
    std::ofstream(staged.tempPath() / "median.png") << "v2";
    staged.commit();
  }
  EXPECT_EQ(readAll(out / "median.png"), "v2");
  EXPECT_EQ(readAll(out / "keep.txt"), "user file");
  fs::remove_all(d);
}

TEST(Homography, MapComposeAndBounds) {
  using fl::geometry::Homography;
  const Homography T = fl::geometry::translation(10, -5);
  const cv::Point2d p = fl::geometry::mapPoint(T, {1, 2});
  EXPECT_DOUBLE_EQ(p.x, 11);
  EXPECT_DOUBLE_EQ(p.y, -3);
  const Homography S(2, 0, 0, 0, 2, 0, 0, 0, 1);
  const cv::Rect2d b = fl::geometry::mappedBounds(T * S, {100, 50});
  EXPECT_DOUBLE_EQ(b.x, 10);
  EXPECT_DOUBLE_EQ(b.y, -5);
  EXPECT_DOUBLE_EQ(b.width, 200);
  EXPECT_DOUBLE_EQ(b.height, 100);
  const Homography P(1, 0.1, 3, 0.02, 1, 1, 1e-4, 2e-4, 1);
  const Homography back = fl::geometry::normalized(P.inv() * P);
  EXPECT_LT(fl::geometry::cornerDistance(back, Homography::eye(), {640, 480}), 1e-9);
  EXPECT_GT(fl::geometry::cornerDistance(P, Homography::eye(), {640, 480}), 1.0);
  const auto a = fl::geometry::toArray(P);
  EXPECT_EQ(fl::geometry::fromArray(a), P);
}

TEST(Polygon, AreaContainsAndSimplicity) {
  fl::geometry::Polygon square{{{0, 0}, {10, 0}, {10, 10}, {0, 10}}};
  EXPECT_DOUBLE_EQ(fl::geometry::signedArea(square), 100.0);
  EXPECT_DOUBLE_EQ(fl::geometry::perimeter(square), 40.0);
  EXPECT_TRUE(fl::geometry::contains(square, {5, 5}));
  EXPECT_FALSE(fl::geometry::contains(square, {15, 5}));
  EXPECT_TRUE(fl::geometry::isSimple(square));
  // L-shape (concave) is simple; the notch is outside.
  fl::geometry::Polygon ell{{{0, 0}, {10, 0}, {10, 4}, {4, 4}, {4, 10}, {0, 10}}};
  EXPECT_TRUE(fl::geometry::isSimple(ell));
  EXPECT_FALSE(fl::geometry::contains(ell, {7, 7}));
  EXPECT_TRUE(fl::geometry::contains(ell, {2, 7}));
  // Bow-tie is self-intersecting.
  fl::geometry::Polygon bow{{{0, 0}, {10, 10}, {10, 0}, {0, 10}}};
  EXPECT_FALSE(fl::geometry::isSimple(bow));
  // Closing duplicate and repeated points are cleaned.
  fl::geometry::Polygon dup{{{0, 0}, {0, 0}, {10, 0}, {10, 10}, {0, 0}}};
  EXPECT_EQ(fl::geometry::cleaned(dup).points.size(), 3u);
  EXPECT_FALSE(fl::geometry::isSimple(fl::geometry::Polygon{{{0, 0}, {1, 1}}}));
}

TEST(ImageMetrics, MaskedPsnrCountsOnlyTheMaskedPixels) {
  cv::Mat a(20, 20, CV_8UC3, cv::Scalar(100, 100, 100)), b = a.clone();
  b(cv::Rect(0, 0, 10, 20)).setTo(cv::Scalar(110, 110, 110));  // left half off by 10 in every channel
  b(cv::Rect(10, 0, 10, 20)).setTo(cv::Scalar(200, 0, 50));     // right half far off
  cv::Mat left(20, 20, CV_8UC1, cv::Scalar(0));
  left(cv::Rect(0, 0, 10, 20)).setTo(255);
  // MSE 100 over the left half: 10·log10(255²/100) = 28.13 dB.
  EXPECT_NEAR(fl::maskedPsnr(a, b, left), 10.0 * std::log10(255.0 * 255.0 / 100.0), 1e-9);
  // Whole image: MSE (100 + (100² + 100² + 50²)/3) / 2 = 3800.
  EXPECT_NEAR(fl::maskedPsnr(a, b), 10.0 * std::log10(255.0 * 255.0 / 3800.0), 1e-9);
  EXPECT_GT(fl::maskedPsnr(a, a), 150.0);  // identical: the floored MSE, not infinity
  EXPECT_THROW(fl::maskedPsnr(a, b(cv::Rect(0, 0, 10, 10)).clone()), std::invalid_argument);
  EXPECT_THROW(fl::maskedPsnr(a, b, left(cv::Rect(0, 0, 5, 5)).clone()), std::invalid_argument);
}
