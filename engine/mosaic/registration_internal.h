#pragma once
// Engine-private helpers of registration.cpp (fl::mosaic::detail), defined in
// registration_features.cpp: feature detection and descriptor matching, sub-pixel refinement,
// seeded homography estimation with the multi-plane search (§4.1.1, §4.1.2), single-pair
// registration from features, the warps into the reference frame, and the bookkeeping on a
// SequenceRegistration (residuals, ground row, dropping kept frames). They were file-local to
// registration.cpp and were split out only to keep that file readable; they are not part of
// the engine's interface (nothing outside engine/mosaic includes this header) and may change
// with the registration at any time.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/mosaic/registration.h"

namespace fl::mosaic::detail {

struct Features {
  cv::Mat gray;  // the image they were detected in (for sub-pixel refinement of matches)
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;  // CV_8U binary (ORB and AKAZE/MLDB): Hamming distance
};

cv::Mat toGray(const cv::Mat& image);

Features detect(const cv::Mat& image, const cv::Mat& mask, const RegistrationOptions& o);

std::vector<std::pair<int, int>> matchFeatures(const Features& fa, const Features& fb,
                                               const RegistrationOptions& o, double radius,
                                               const geometry::Homography& prior = geometry::Homography::eye());

void refineMatches(const cv::Mat& grayA, const cv::Mat& grayB, const std::vector<cv::Point2f>& src,
                   std::vector<cv::Point2f>& dst, std::vector<uchar>& keep, double max_shift);

std::uint64_t mixSeed(std::uint64_t seed, std::uint64_t key);

struct Estimate {
  geometry::Homography H = geometry::Homography::eye();
  std::vector<uchar> inlier;
  int inliers = 0;
  bool ok = false;
};

Estimate estimateHomography(const std::vector<cv::Point2f>& src, const std::vector<cv::Point2f>& dst,
                            const RegistrationOptions& o, std::uint64_t key);

// A facade scene holds several planes (§4.1 assumes one): RANSAC returns the one with the most
// matches, which need not be the one wanted. Up to max_planes - 1 further planes are fitted,
// each to the matches no earlier plane holds; the search stops at the first plane with fewer
// than `need` inliers or that `valid` rejects. `better(alt, idx)` (alt's inliers index the
// matches idx) says whether a plane replaces the current choice `e`; the chosen plane's
// inlier mask is then re-expressed over all matches. `key(plane)` seeds each fit.
template <class Key, class Valid, class Better>
void searchFurtherPlanes(const std::vector<cv::Point2f>& src, const std::vector<cv::Point2f>& dst,
                         const RegistrationOptions& o, int maxPlanes, int need, Estimate& e, Key key,
                         Valid valid, Better better) {
  std::vector<uchar> used = e.inlier;
  for (int plane = 1; plane < maxPlanes; ++plane) {
    std::vector<cv::Point2f> rs, rd;
    std::vector<std::size_t> idx;
    for (std::size_t k = 0; k < src.size(); ++k)
      if (!used[k]) {
        rs.push_back(src[k]);
        rd.push_back(dst[k]);
        idx.push_back(k);
      }
    if (static_cast<int>(rs.size()) < need) break;
    const Estimate alt = estimateHomography(rs, rd, o, key(plane));
    if (!alt.ok || alt.inliers < need || !valid(alt)) break;
    for (std::size_t k = 0; k < idx.size(); ++k)
      if (alt.inlier[k]) used[idx[k]] = 1;
    if (!better(alt, idx)) continue;
    Estimate chosen;
    chosen.H = alt.H;
    chosen.ok = true;
    chosen.inliers = alt.inliers;
    chosen.inlier.assign(src.size(), 0);
    for (std::size_t k = 0; k < idx.size(); ++k) chosen.inlier[idx[k]] = alt.inlier[k];
    e = std::move(chosen);
  }
}

double rmsResidual(const geometry::Homography& H, const std::vector<cv::Point2f>& a,
                   const std::vector<cv::Point2f>& b);

bool plausible(const geometry::Homography& H, cv::Size size);

PairRegistration registerFeatures(const Features& fa, const Features& fb, cv::Size sizeA,
                                  const RegistrationOptions& o, const std::string& what,
                                  std::uint64_t key, double radius = 0.0,
                                  const geometry::Homography& prior = geometry::Homography::eye());

Features strongest(const Features& f, int n);

cv::Rect toRect(const cv::Rect2d& r);

void warpInto(const cv::Mat& frame, const geometry::Homography& H, const cv::Rect& roi, cv::Mat& out,
              cv::Mat& mask);

double chainResidual(const SequenceRegistration& reg, std::vector<double>* perFrame);

std::string pairName(const std::vector<std::string>& names, int a, int b);

PairRegistration registerAdjacent(const Features& fa, const Features& fb, cv::Size size,
                                  const RegistrationOptions& options, const std::string& what,
                                  int key, bool havePrior, const geometry::Homography& prior,
                                  const JobContext& ctx);

double perspectiveRatio(const geometry::Homography& H, cv::Size size);

int groundRow(const SequenceRegistration& reg, cv::Size size);

void dropKept(SequenceRegistration& reg, std::vector<int> drop);

}  // namespace fl::mosaic::detail
