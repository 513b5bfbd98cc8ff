#include "engine/mosaic/registration.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <set>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "engine/core/error.h"
#include "engine/core/memory.h"
#include "engine/mosaic/feature_types.h"
#include "engine/mosaic/registration_internal.h"

namespace fl::mosaic {

FeatureType parseFeatureType(const std::string& name) {
  if (name == "orb") return FeatureType::Orb;
  if (name == "akaze") return FeatureType::Akaze;
  throw OptionError("features", "unknown feature type '" + name + "' (expected orb or akaze)");
}

std::string toString(FeatureType type) { return type == FeatureType::Orb ? "orb" : "akaze"; }

std::vector<std::string> featureTypeNames() { return {toString(FeatureType::Orb), toString(FeatureType::Akaze)}; }

void RegistrationOptions::Check() const {
  require(max_features >= 50 && max_features <= 100000, "max_features",
          "must be in [50, 100000]");
  require(ratio > 0.0 && ratio <= 1.0, "ratio", "must be in (0, 1]");
  require(ransac_reproj_px > 0.0 && ransac_reproj_px < 100.0, "ransac_reproj_px",
          "must be in (0, 100) px");
  require(ransac_max_iters >= 10, "ransac_max_iters", "must be >= 10");
  require(ransac_confidence > 0.0 && ransac_confidence < 1.0, "ransac_confidence",
          "must be in (0, 1)");
  require(min_inliers >= 4, "min_inliers", "must be >= 4 (a homography needs 4 points)");
  require(reference >= -1, "reference", "must be -1 (middle frame) or a frame index");
  require(max_matches >= 20, "max_matches", "must be >= 20");
  require(refine_neighbours >= 1 && refine_neighbours <= 8, "refine_neighbours",
          "must be in [1, 8]");
  require(reconnect_attempts >= 0 && reconnect_attempts <= 100, "reconnect_attempts",
          "must be in [0, 100]");
  require(direct_max_shift > 0.0 && direct_max_shift <= 0.5, "direct_max_shift",
          "must be in (0, 0.5] frame diagonals");
  require(direct_radius > 0.0 && direct_radius <= 0.5, "direct_radius", "must be in (0, 0.5] frame diagonals");
  require(direct_reproj_px > 0.0 && direct_reproj_px < 50.0, "direct_reproj_px", "must be in (0, 50) px");
  require(direct_min_overlap > 0.0 && direct_min_overlap <= 1.0, "direct_min_overlap", "must be in (0, 1]");
  require(max_skip_deviation >= 0.0 && max_skip_deviation <= 10.0, "max_skip_deviation",
          "must be in [0, 10] (0: not checked)");
  require(max_unanchored_perspective == 0.0 || max_unanchored_perspective > 1.0, "max_unanchored_perspective",
          "must be 0 (off) or > 1");
  plausibility.Check();
  require(memory_budget >= 0, "memory_budget", "must be >= 0 bytes (0: half the machine's RAM)");
}

int defaultReference(int n) { return (n + 1) / 2 - 1; }

namespace {

// Bytes a pixel AKAZE's nonlinear scale space holds while detecting (4 octaves x 4 sublevels of
// ~10 float maps, the finest at full size): what the wide-baseline fallback checks the budget for.
constexpr double kAkazeBytesPerPixel = 200.0;

}  // namespace

using namespace detail;

double pairResidual(const SequenceRegistration& reg, const std::vector<geometry::Homography>& H,
                    std::vector<double>* perFrame) {
  double sum = 0.0;
  std::size_t n = 0;
  if (perFrame) perFrame->assign(H.size(), 0.0);
  for (const auto& p : reg.pairs) {
    double s = 0.0;
    for (std::size_t k = 0; k < p.pts_a.size(); ++k) {
      const cv::Point2d qa = geometry::mapPoint(H[p.a], cv::Point2d(p.pts_a[k]));
      const cv::Point2d qb = geometry::mapPoint(H[p.b], cv::Point2d(p.pts_b[k]));
      s += (qa.x - qb.x) * (qa.x - qb.x) + (qa.y - qb.y) * (qa.y - qb.y);
    }
    sum += s;
    n += p.pts_a.size();
    if (perFrame && !p.pts_a.empty()) {
      // Attribute the pair to the frame farther from the reference.
      const int far = (p.a < reg.reference) ? p.a : p.b;
      (*perFrame)[far] = std::sqrt(s / static_cast<double>(p.pts_a.size()));
    }
  }
  return n ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
}

PairRegistration registerPair(const cv::Mat& a, const cv::Mat& b, const RegistrationOptions& options,
                              const std::string& what, const cv::Mat& mask_a,
                              const cv::Mat& mask_b) {
  options.Check();
  const Features fa = detect(a, mask_a, options);
  const Features fb = detect(b, mask_b, options);
  PairRegistration r = registerFeatures(fa, fb, a.size(), options, what, 0);
  r.a = 0;
  r.b = 1;
  return r;
}

SequenceRegistration registerSequence(const std::vector<cv::Mat>& frames,
                                      const std::vector<std::string>& names,
                                      const RegistrationOptions& options, const JobContext& ctx) {
  options.Check();
  const int N = static_cast<int>(frames.size());
  if (N < 2) throw InputError("sequence", "needs at least 2 frames, got " + std::to_string(N));
  std::vector<std::string> nm = names;
  for (int t = static_cast<int>(nm.size()); t < N; ++t) nm.push_back("frame " + std::to_string(t));
  const cv::Size size = frames[0].size();
  for (int t = 1; t < N; ++t)
    if (frames[t].size() != size)
      throw InputError(nm[t], "frame " + std::to_string(t) + " is " +
                                  std::to_string(frames[t].cols) + "x" +
                                  std::to_string(frames[t].rows) + " but frame 0 is " +
                                  std::to_string(size.width) + "x" + std::to_string(size.height));

  int ref0 = options.reference < 0 ? defaultReference(N) : options.reference;
  if (ref0 >= N)
    throw OptionError("reference", "reference frame " + std::to_string(ref0) +
                                       " does not exist (the sequence has " +
                                       std::to_string(N) + " frames)");
  const std::int64_t budget = resolveMemoryBudget(options.memory_budget);
  const double refineShare = options.refine ? 0.4 : 0.0;
  const JobContext match = ctx.sub(0.0, 1.0 - refineShare);

  // 1) Features per frame. Each keeps its grey image (sub-pixel refinement): check them
  //    against the budget before detecting.
  checkBudget(double(N) * size.area() * 2.0, budget, "sequence",
              "feature detection on " + std::to_string(N) + " frames of " +
              std::to_string(size.width) + "x" + std::to_string(size.height));
  match.setProgress(0.0, "matching");
  // Detection is independent per frame: run it in parallel (ORB itself is mostly serial).
  std::vector<Features> feats(N);
  cv::parallel_for_(cv::Range(0, N), [&](const cv::Range& r) {
    for (int t = r.start; t < r.end; ++t) {
      if (ctx.stopRequested()) return;
      feats[t] = detect(frames[t], {}, options);
    }
  }, N);
  match.throwIfCancelled();
  match.setProgress(0.4, "matching");
  const JobContext pairing = match.sub(0.4, 1.0);

  // 2) Frame-to-frame homographies. First every adjacent pair (t, t+1), in order, each guided
  //    by the previous pair's motion (the camera moves smoothly). Then the chain outward from
  //    the reference (§4.1.1 chains to it): each frame joins through its nearest kept
  //    neighbour toward the reference. A frame that does not register to it (another building,
  //    a blank wall, too little overlap) or whose homography no lateral walk produces (a
  //    rotated copy, a mirror, an exploding footprint) is dropped with its reason, and the next
  //    one is registered to the same kept neighbour, skipping it: the job goes on with the rest
  //    instead of refusing the sequence.
  SequenceRegistration reg;
  std::vector<PairRegistration> adjacent(static_cast<std::size_t>(N - 1));
  std::vector<std::string> adjacentError(static_cast<std::size_t>(N - 1));
  // The wide-baseline fallback's AKAZE features, detected only for the frames of pairs ORB
  // cannot register (they share the grey image of feats[t]).
  RegistrationOptions wideOptions = options;
  wideOptions.features = FeatureType::Akaze;
  std::vector<Features> wideFeats(static_cast<std::size_t>(N));
  std::vector<char> wideDone(static_cast<std::size_t>(N), 0);
  const auto wideOf = [&](int t) -> const Features& {
    if (!wideDone[t]) {
      checkBudget(double(N) * size.area() * 2.0 + kAkazeBytesPerPixel * double(size.area()), budget, nm[t],
                  "wide-baseline features of frame " + std::to_string(t));
      wideFeats[t] = detect(feats[t].gray, {}, wideOptions);
      wideDone[t] = 1;
    }
    return wideFeats[t];
  };
  // H: a -> b with ORB, and when ORB cannot register the pair (or registers it implausibly)
  // with AKAZE; `why` is ORB's reason when neither does.
  const auto registerWithFallback = [&](int a, int b, bool prior, const geometry::Homography& predicted,
                                        PairRegistration& p, std::string& why) {
    const std::string what = pairName(nm, a, b);
    why.clear();
    try {
      p = registerAdjacent(feats[a], feats[b], size, options, what, a, prior, predicted, ctx);
      if (const std::string bad = implausiblePair(p.H, size, options.plausibility); !bad.empty()) why = what + ": " + bad;
    } catch (const InputError& e) {
      why = e.what();
    }
    if (why.empty() || !options.wide_baseline_fallback) return;
    try {
      PairRegistration w = registerAdjacent(wideOf(a), wideOf(b), size, wideOptions, what, a, prior, predicted, ctx);
      if (!implausiblePair(w.H, size, options.plausibility).empty()) return;
      ctx.info(what + " registered by the wide-baseline fallback (akaze: " + std::to_string(w.inliers) +
               " inliers of " + std::to_string(w.matches) + " matches) after orb: " + why);
      p = std::move(w);
      why.clear();
      ++reg.pairs_wide;
    } catch (const InputError& e) {
      ctx.log(LogLevel::Debug, "wide-baseline fallback failed too: " + std::string(e.what()));
    }
  };
  for (int t = 0; t + 1 < N; ++t) {
    match.throwIfCancelled();
    const bool prior = t > 0 && adjacentError[t - 1].empty();
    registerWithFallback(t, t + 1, prior, prior ? adjacent[t - 1].H : geometry::Homography::eye(), adjacent[t],
                         adjacentError[t]);
    pairing.setProgress(0.9 * double(t + 1) / (N - 1), "matching");
  }
  const auto pairBad = [&](int a) {
    return !adjacentError[a].empty() || !implausiblePair(adjacent[a].H, size, options.plausibility).empty();
  };
  // Pairs (a, b) with b - a > 1, across frames that do not register: the nearest adjacent pair
  // that touches none of them, its motion repeated b - a times, predicts where b lands (brute
  // force on the strongest keypoints locks onto the wrong window of a repeated facade more
  // easily). Registered once, for the reference choice and the chain alike.
  struct Across {
    PairRegistration p;
    std::string why;
  };
  std::map<std::pair<int, int>, Across> across;
  const auto registerAcross = [&](int a, int b) -> const Across& {
    if (const auto it = across.find({a, b}); it != across.end()) return it->second;
    int best = -1;
    for (int i = 0; i + 1 < N; ++i) {
      if (pairBad(i) || (i + 1 > a && i < b)) continue;
      if (best < 0 || std::abs(i - a) < std::abs(best - a)) best = i;
    }
    const bool prior = best >= 0;
    geometry::Homography predicted = geometry::Homography::eye();
    for (int i = a; prior && i < b; ++i) predicted = geometry::normalized(adjacent[best].H * predicted);
    Across r;
    registerWithFallback(a, b, prior, predicted, r.p, r.why);
    // Only across one frame, and only where the pairs on both sides of the gap show a camera
    // moving steadily (their motions, repeated, agree): elsewhere the prediction says little.
    const bool steady = b - a == 2 && a >= 1 && b + 1 < N && !pairBad(a - 1) && !pairBad(b);
    if (r.why.empty() && steady && options.max_skip_deviation > 0.0) {
      // A repeated facade (a window lattice) matches one period off as well as it matches
      // right, and across a gap the guided search is wide: the skip pair must move the frame
      // about as its neighbours do (a camera walking steadily), not a window farther.
      // Largest disagreement over the frame's corners and centre (a wrong plane shows at the
      // corners first), against the prediction's motion at the centre.
      double dev = 0.0;
      for (const cv::Point2d p : {cv::Point2d(0, 0), cv::Point2d(size.width, 0), cv::Point2d(size.width, size.height),
                                  cv::Point2d(0, size.height), cv::Point2d(0.5 * size.width, 0.5 * size.height)}) {
        const cv::Point2d q = geometry::mapPoint(r.p.H, p), e = geometry::mapPoint(predicted, p);
        dev = std::max(dev, std::hypot(q.x - e.x, q.y - e.y));
      }
      const cv::Point2d c(0.5 * size.width, 0.5 * size.height), ce = geometry::mapPoint(predicted, c);
      const double mot = std::hypot(ce.x - c.x, ce.y - c.y);
      const double limit = std::max(0.06 * std::max(size.width, size.height) + 10.0, options.max_skip_deviation * mot);
      const geometry::Homography before = geometry::normalized(adjacent[a - 1].H * adjacent[a - 1].H);
      const geometry::Homography after = geometry::normalized(adjacent[b].H * adjacent[b].H);
      const double spread = geometry::cornerDistance(before, after, size);
      ctx.log(LogLevel::Debug, pairName(nm, a, b) + " across a gap: " + std::to_string(dev) + " px off the prediction (" +
                                   std::to_string(mot) + " px motion), neighbours disagree by " +
                                   std::to_string(spread) + " px, limit " + std::to_string(limit) + " px");
      if (spread < limit && dev > limit) {
        char why[240];
        std::snprintf(why, sizeof why,
                      "%s: moves the frame %.0f px away from the motion of the neighbouring pairs (%.0f px "
                      "predicted, at most %.0f px off): a repeated facade matched one period off?",
                      pairName(nm, a, b).c_str(), dev, mot, limit);
        r.why = why;
      }
    }
    return across.emplace(std::make_pair(a, b), std::move(r)).first->second;
  };
  if (options.reference < 0) {
    // A real walk is not one lateral pass (Herz-Jesu P25 steps back, turns to a side wall and
    // comes back): the middle frame of §4.1.1 can be an oblique view from which most of the
    // walk is implausibly foreshortened. The reference is the frame from which the most frames
    // chain plausibly through their adjacent pairs (matrix products only, no matching), the
    // middle frame among equals — for a lateral scan, ceil(N/2) - 1 as in §4.1.1.
    // A broken frame (another building, a rotated copy) breaks both its pairs; the chain
    // builder below goes around it by registering its neighbours to each other, so the count
    // does too (one-frame gaps): otherwise a broken frame beside the middle moves the reference
    // to the far end of the longest unbroken run, from which the other side of the walk is too
    // oblique to keep.
    const auto chainable = [&](int r) {
      int count = 1;
      for (const int dir : {-1, +1}) {
        geometry::Homography H = geometry::Homography::eye();
        int c = r;  // the last frame counted
        while (true) {
          const int t = c + dir;
          if (t < 0 || t >= N) break;
          const int a = std::min(c, t);
          if (!pairBad(a)) {
            const geometry::Homography Ht =
                geometry::normalized(dir < 0 ? H * adjacent[a].H : H * adjacent[a].H.inv());
            if (implausibleChain(Ht, size, options.plausibility).empty()) {
              H = Ht;
              c = t;
              ++count;
              continue;
            }
          }
          const int u = c + 2 * dir;
          if (u < 0 || u >= N) break;
          const Across& x = registerAcross(std::min(c, u), std::max(c, u));
          if (!x.why.empty()) break;
          const geometry::Homography Hu = geometry::normalized(dir < 0 ? H * x.p.H : H * x.p.H.inv());
          if (!implausibleChain(Hu, size, options.plausibility).empty()) break;
          H = Hu;
          c = u;
          ++count;
        }
      }
      return count;
    };
    const int middle = defaultReference(N);
    int best = chainable(middle);
    for (int d = 1; d < N; ++d)
      for (const int r : {middle - d, middle + d}) {
        if (r < 0 || r >= N) continue;
        const int c = chainable(r);
        if (c > best) {
          best = c;
          ref0 = r;
        }
      }
    if (ref0 != middle)
      ctx.info("reference frame " + std::to_string(ref0) + " (" + nm[ref0] + "): " + std::to_string(best) +
               " frames chain plausibly to it, " + std::to_string(chainable(middle)) + " to the middle frame");
  }
  std::vector<geometry::Homography> toRef(N, geometry::Homography::eye());
  std::vector<char> keep(N, 0);
  keep[ref0] = 1;
  std::vector<PairRegistration> pairTo(N);  // t's pair with its kept neighbour toward ref0
  for (const int dir : {-1, +1}) {
    int k = ref0;  // the kept neighbour toward the reference
    for (int t = ref0 + dir; t >= 0 && t < N; t += dir) {
      match.throwIfCancelled();
      const int a = std::min(k, t), b = std::max(k, t);  // H maps a -> b
      const std::string what = pairName(nm, a, b);
      std::string why;
      PairRegistration p;
      if (b - a == 1) {
        p = adjacent[a];
        why = adjacentError[a];
      } else {
        const Across& x = registerAcross(a, b);  // skipping dropped frames
        p = x.p;
        why = x.why;
      }
      if (why.empty()) {
        why = implausiblePair(p.H, size, options.plausibility);
        if (!why.empty()) why = what + ": " + why;
      }
      geometry::Homography Ht;
      if (why.empty()) {
        // dir < 0: t = a, H: t -> k; dir > 0: t = b, H: k -> t.
        Ht = geometry::normalized(dir < 0 ? toRef[k] * p.H : toRef[k] * p.H.inv());
        why = implausibleChain(Ht, size, options.plausibility);
        if (!why.empty())
          why = "frame " + std::to_string(t) + " (" + nm[t] + ") to the reference frame " +
                std::to_string(ref0) + ": " + why;
      }
      if (!why.empty() && options.reconnect_attempts > 0) {
        // A walk that comes back (Herz-Jesu P25 passes the same portals twice) sees the same
        // part of the facade again: try the kept frames nearest in the sequence, other than k,
        // before dropping t. The pair is not one of the chain's (i, i+1): no correspondences
        // are kept for the bundle adjustment.
        std::vector<int> cands;
        for (int u = 0; u < N; ++u)
          if (keep[u] && u != k) cands.push_back(u);
        std::stable_sort(cands.begin(), cands.end(),
                         [&](int x, int y) { return std::abs(x - t) < std::abs(y - t); });
        if (static_cast<int>(cands.size()) > options.reconnect_attempts)
          cands.resize(static_cast<std::size_t>(options.reconnect_attempts));
        for (const int u : cands) {
          const int a2 = std::min(u, t), b2 = std::max(u, t);
          try {
            const PairRegistration q = registerAdjacent(feats[a2], feats[b2], size, options, pairName(nm, a2, b2),
                                                        a2, false, geometry::Homography::eye(), ctx);
            if (!implausiblePair(q.H, size, options.plausibility).empty()) continue;
            const geometry::Homography H2 = geometry::normalized(t == a2 ? toRef[u] * q.H : toRef[u] * q.H.inv());
            if (!implausibleChain(H2, size, options.plausibility).empty()) continue;
            ctx.info("frame " + std::to_string(t) + " (" + nm[t] + ") registered to frame " + std::to_string(u) +
                     " (" + nm[u] + ") instead: " + why);
            Ht = H2;
            why.clear();
            p = PairRegistration();
            p.matches = q.matches;
            p.inliers = q.inliers;
            break;
          } catch (const InputError&) {
          }
        }
      }
      if (!why.empty()) {
        reg.dropped.push_back({t, nm[t], why});
        ctx.warn("dropped frame " + std::to_string(t) + " (" + nm[t] + "): " + why);
        continue;
      }
      toRef[t] = Ht;
      keep[t] = 1;
      pairTo[t] = std::move(p);
      k = t;
    }
  }
  pairing.setProgress(1.0, "matching");
  std::sort(reg.dropped.begin(), reg.dropped.end(),
            [](const DroppedFrame& x, const DroppedFrame& y) { return x.index < y.index; });
  for (int t = 0; t < N; ++t)
    if (keep[t]) reg.kept.push_back(t);
  if (reg.kept.size() < 2) {
    const std::string first = reg.dropped.empty() ? std::string() : reg.dropped.front().reason;
    throw InputError(nm[ref0], "no frame registers to the reference frame " + std::to_string(ref0) +
                                   " (" + nm[ref0] + "); " + first);
  }
  feats.clear();
  wideFeats.clear();
  across.clear();

  // The kept frames from here on: indices 0..K-1, pairs (i, i+1).
  const int K = static_cast<int>(reg.kept.size());
  std::vector<int> pos(N, -1);
  for (int i = 0; i < K; ++i) pos[reg.kept[i]] = i;
  reg.reference = pos[ref0];
  const int ref = reg.reference;
  std::vector<cv::Mat> kf(K);
  for (int i = 0; i < K; ++i) kf[i] = frames[reg.kept[i]];
  reg.to_reference.resize(K);
  for (int i = 0; i < K; ++i) reg.to_reference[i] = toRef[reg.kept[i]];
  reg.pairs.resize(K - 1);
  for (int i = 0; i < K; ++i) {
    if (i == ref) continue;
    PairRegistration& p = pairTo[reg.kept[i]];
    const int lo = i < ref ? i : i - 1;  // the pair (lo, lo + 1) this frame belongs to
    p.a = lo;
    p.b = lo + 1;
    // A frame registered to another than its kept neighbour: the pair's H as the chain has it.
    if (p.pts_a.empty()) p.H = geometry::normalized(reg.to_reference[lo + 1].inv() * reg.to_reference[lo]);
    reg.pairs[lo] = std::move(p);
  }
  reg.chained = reg.to_reference;
  reg.rms_chained_px = chainResidual(reg, &reg.frame_rms_px);
  reg.rms_refined_px = reg.rms_chained_px;

  // 3) Refinement: match each warped frame against already-refined warped neighbours nearer
  //    the reference (outward from it) and compose the correction: H_t,ref <- C H_t,ref.
  if (options.refine && K > 1) {
    const JobContext refine = ctx.sub(1.0 - refineShare, 1.0);
    refine.setProgress(0.0, "refining");
    std::vector<int> order;
    for (int t = ref + 1; t < K; ++t) order.push_back(t);
    for (int t = ref - 1; t >= 0; --t) order.push_back(t);
    RegistrationOptions ro = options;
    ro.cross_check = true;
    // Chained drift is a few px: search that far around the current alignment.
    const double radius = 2.0 * options.refine_max_shift_px + 4.0;
    // Each refined frame is warped and its features detected once, then reused as the
    // neighbour of the frames farther out.
    struct Warped {
      cv::Rect roi;  // in reference coordinates
      cv::Mat gray, mask;
      Features f;
      double bytes() const { return 2.0 * roi.area(); }
    };
    std::vector<Warped> cache(static_cast<std::size_t>(K));
    double held = 0.0;  // bytes of the cache
    // The warp ROI comes from the chained homography: check it (gray + mask + the erosion's
    // and detector's temporaries, ~4 bytes a pixel) with what the cache holds, before warping.
    const auto warpDetect = [&](int t) {
      Warped w;
      w.roi = toRect(geometry::mappedBounds(reg.to_reference[t], size));
      checkBudget(held + 4.0 * double(w.roi.area()), budget,
                  nm[reg.kept[t]],
                  "refining frame " + std::to_string(reg.kept[t]) + " (a " +
                      std::to_string(w.roi.width) + "x" + std::to_string(w.roi.height) + " warp)");
      warpInto(kf[t], reg.to_reference[t], w.roi, w.gray, w.mask);
      w.f = detect(w.gray, w.mask, ro);
      return w;
    };
    cache[ref] = warpDetect(ref);
    held += cache[ref].bytes();
    int done = 0, corrected = 0;
    for (int t : order) {
      refine.throwIfCancelled();
      const int step = t > ref ? -1 : 1;  // toward the reference
      Warped wt = warpDetect(t);
      refine.throwIfCancelled();
      std::vector<cv::Point2f> src, dst;  // reference coordinates: W_t -> W_n
      for (int k = 1; k <= options.refine_neighbours; ++k) {
        const int n = t + k * step;
        if (n < 0 || n >= K || (step < 0 ? n < ref : n > ref)) break;
        const Warped& wn = cache[n];
        if ((wt.roi & wn.roi).area() < 64 * 64) continue;
        // t-local -> n-local coordinates.
        const geometry::Homography shift = geometry::translation(wt.roi.x - wn.roi.x, wt.roi.y - wn.roi.y);
        std::vector<cv::Point2f> ps, pd;
        for (const auto& [i, j] : matchFeatures(wt.f, wn.f, ro, radius, shift)) {
          ps.push_back(wt.f.keypoints[i].pt);
          pd.push_back(wn.f.keypoints[j].pt);
        }
        std::vector<uchar> keepMatch(ps.size(), 1);
        const cv::Point2f ot(float(wt.roi.x), float(wt.roi.y)), on(float(wn.roi.x), float(wn.roi.y));
        if (options.subpixel) {
          // LK needs equal-size images: track within the overlap.
          const cv::Rect I = wt.roi & wn.roi;
          const cv::Point2f oi(float(I.x), float(I.y));
          for (auto& p : ps) p += ot - oi;
          for (auto& p : pd) p += on - oi;
          refineMatches(wt.gray(I - wt.roi.tl()), wn.gray(I - wn.roi.tl()), ps, pd, keepMatch, 2.0);
          for (auto& p : ps) p -= ot - oi;
          for (auto& p : pd) p -= on - oi;
        }
        for (std::size_t q = 0; q < ps.size(); ++q) {
          const int px = cvRound(ps[q].x), py = cvRound(ps[q].y);
          const int qx = cvRound(pd[q].x), qy = cvRound(pd[q].y);
          if (keepMatch[q] && px >= 0 && py >= 0 && px < wt.mask.cols && py < wt.mask.rows &&
              wt.mask.at<uchar>(py, px) && qx >= 0 && qy >= 0 && qx < wn.mask.cols &&
              qy < wn.mask.rows && wn.mask.at<uchar>(qy, qx)) {
            src.push_back(ps[q] + ot);
            dst.push_back(pd[q] + on);
          }
        }
      }
      // The RANSAC key is the frame's input index, so dropping another frame does not change
      // this frame's sampling.
      const Estimate e = estimateHomography(
          src, dst, options, 1'000'000ull + static_cast<std::uint64_t>(reg.kept[t]));
      // Accept only a small correction: refinement fixes drift (§4.1.1: "usually within 2-3
      // pixels"), it does not re-register.
      const double moved = e.ok ? geometry::cornerDistance(e.H * reg.to_reference[t], reg.to_reference[t], size)
                                : std::numeric_limits<double>::infinity();
      const bool ok = e.ok && e.inliers >= options.min_inliers && moved < options.refine_max_shift_px;
      ctx.log(LogLevel::Debug, "refine " + std::to_string(reg.kept[t]) + ": " + std::to_string(src.size()) +
                                   " matches, " + std::to_string(e.inliers) + " inliers, shift " +
                                   std::to_string(moved));
      if (ok) {
        // Frames farther out were chained through t: carry the correction along so they stay
        // within the matching radius of their (refined) neighbour.
        for (int u = t; u >= 0 && u < K; u -= step)
          reg.to_reference[u] = geometry::normalized(e.H * reg.to_reference[u]);
        // Re-warp t with its corrected homography; its features move with the correction
        // (descriptors are unaffected by a sub-pixel shift).
        const cv::Rect old = wt.roi;
        wt.roi = toRect(geometry::mappedBounds(reg.to_reference[t], size));
        checkBudget(held + 4.0 * double(wt.roi.area()), budget,
                    nm[reg.kept[t]], "refining frame " + std::to_string(reg.kept[t]));
        warpInto(kf[t], reg.to_reference[t], wt.roi, wt.gray, wt.mask);
        const geometry::Homography move = geometry::translation(-wt.roi.x, -wt.roi.y) * e.H *
                                      geometry::translation(old.x, old.y);
        for (auto& kp : wt.f.keypoints) {
          const cv::Point2d q = geometry::mapPoint(move, cv::Point2d(kp.pt));
          kp.pt = cv::Point2f(static_cast<float>(q.x), static_cast<float>(q.y));
        }
        ++corrected;
      } else {
        ctx.log(LogLevel::Debug, "refinement of frame " + std::to_string(reg.kept[t]) + " (" +
                                     nm[reg.kept[t]] + ") skipped: " + std::to_string(e.inliers) +
                                     " inliers");
      }
      held += wt.bytes();
      cache[t] = std::move(wt);
      // The next frame outward matches against t and the refine_neighbours - 1 before it: the
      // one beyond those is no longer needed (the reference is, by the other side).
      const int stale = t + options.refine_neighbours * step;
      if (stale >= 0 && stale < K && stale != ref && !cache[stale].gray.empty()) {
        held -= cache[stale].bytes();
        cache[stale] = Warped();
      }
      if (t == K - 1)  // the far side is done: only the reference is needed by the other
        for (int u = ref + 1; u < K; ++u)
          if (!cache[u].gray.empty()) {
            held -= cache[u].bytes();
            cache[u] = Warped();
          }
      refine.setProgress(double(++done) / static_cast<double>(order.size()), "refining");
    }
    reg.refined = corrected > 0;
    reg.rms_refined_px = chainResidual(reg, &reg.frame_rms_px);
  }

  // 4) Direct registration to the reference frame (see RegistrationOptions): outward from the
  //    reference, each frame warped into the reference frame (only the part inside it: the
  //    buffer is at most a frame) is matched against the reference's own features near the
  //    chained position, ground rows masked, and the correction composed onto it and onto the
  //    frames chained through it.
  reg.direct_shift_px.assign(static_cast<std::size_t>(K), -1.0);
  reg.direct_inliers.assign(static_cast<std::size_t>(K), 0);
  if (options.direct_to_reference && K > 1) {
    const cv::Rect frameRect(0, 0, size.width, size.height);
    const double diag = std::hypot(size.width, size.height);
    cv::Mat refMask(size, CV_8U, cv::Scalar(255));
    if (options.mask_ground) {
      reg.ground_row = groundRow(reg, size);
      if (reg.ground_row > 0) refMask.rowRange(reg.ground_row, size.height).setTo(0);
    }
    checkBudget(6.0 * double(size.area()), budget, nm[reg.kept[ref]], "direct registration to the reference frame");
    const Features fr = detect(kf[ref], refMask, options);
    RegistrationOptions dro = options;
    dro.ransac_reproj_px = options.direct_reproj_px;
    const double radius = options.direct_radius * diag;
    Features frWide;  // the reference frame's AKAZE features, detected when first needed
    bool frWideDone = false;
    const auto wideReference = [&]() -> const Features& {
      if (!frWideDone) {
        frWide = detect(fr.gray, refMask, wideOptions);
        frWideDone = true;
      }
      return frWide;
    };
    struct Direct {
      std::vector<cv::Point2f> s2, d2;  // the warped frame's points -> the reference frame's (reference coordinates)
      Estimate e;
      double moved = std::numeric_limits<double>::infinity();
      std::string why;  // empty: accepted
    };
    // RANSAC on the correspondences, the dominant plane among several, and the gates.
    const auto fit = [&](Direct& d, int t) {
      const std::vector<cv::Point2f>& s2 = d.s2;
      const std::vector<cv::Point2f>& d2 = d.d2;
      Estimate& e = d.e;
      e = estimateHomography(s2, d2, dro, 2'000'000ull + static_cast<std::uint64_t>(reg.kept[t]));
      // A real facade is several planes (wings that project, a body set back, roofs): the
      // plane with the most inliers can be the small, strongly textured one. Other planes are
      // looked for among the outliers, and the one whose inliers cover the most of the
      // reference frame (cells of a grid) is the dominant plane (§4.1.1 assumes one plane).
      if (e.ok && e.inliers >= options.min_inliers) {
        const double cell = std::max(16.0, diag / 48.0);
        const auto cover = [&](const std::vector<uchar>& in, const std::vector<std::size_t>* idx) {
          std::set<std::pair<int, int>> cells;
          for (std::size_t q = 0; q < in.size(); ++q)
            if (in[q]) {
              const cv::Point2f& p = d2[idx ? (*idx)[q] : q];
              cells.emplace(static_cast<int>(p.x / cell), static_cast<int>(p.y / cell));
            }
          return static_cast<int>(cells.size());
        };
        int bestCover = cover(e.inlier, nullptr);
        searchFurtherPlanes(
            s2, d2, dro, options.max_planes, std::max(options.min_inliers, static_cast<int>(0.3 * e.inliers)), e,
            [&](int plane) {
              return 2'000'000ull + 1000ull * static_cast<std::uint64_t>(plane) + static_cast<std::uint64_t>(reg.kept[t]);
            },
            [](const Estimate&) { return true; },
            [&](const Estimate& alt, const std::vector<std::size_t>& idx) {
              const int c = cover(alt.inlier, &idx);
              if (c <= bestCover) return false;
              bestCover = c;
              return true;
            });
      }
      // How far the chain was off where the frame and the reference see the same facade: the
      // correction's median motion at its inliers (the frame's corners lie on sky and ground,
      // where a homography fitted to the overlap extrapolates, and say little).
      if (e.ok) {
        std::vector<double> m;
        for (std::size_t q = 0; q < s2.size(); ++q)
          if (e.inlier[q]) {
            const cv::Point2d p = geometry::mapPoint(e.H, cv::Point2d(s2[q]));
            m.push_back(std::hypot(p.x - s2[q].x, p.y - s2[q].y));
          }
        if (!m.empty()) {
          std::nth_element(m.begin(), m.begin() + static_cast<std::ptrdiff_t>(m.size() / 2), m.end());
          d.moved = m[m.size() / 2];
        }
      }
      if (!e.ok || e.inliers < options.min_inliers)
        d.why = std::to_string(e.inliers) + " inliers of " + std::to_string(s2.size()) + " matches";
      else if (d.moved > options.direct_max_shift * diag)
        d.why = "the correction moves the facade by " + std::to_string(int(d.moved)) + " px";
      else if (const std::string bad = implausibleChain(geometry::normalized(e.H * reg.to_reference[t]), size,
                                                        options.plausibility);
               !bad.empty())
        d.why = bad;
    };
    // What a frame is matched against directly: the reference frame itself, or (for the frames
    // it cannot anchor) an anchored neighbour warped into the reference frame. `gray`/`mask`
    // cover the rectangle at `tl` (reference coordinates); features are local to it.
    struct Target {
      cv::Mat gray, mask;
      cv::Point2f tl;
      const Features* orb = nullptr;
      std::function<const Features&()> akaze;
    };
    // Descriptor matches of the warped frame (roi-local features ft) against the target's
    // features near the chained position, sub-pixel by LK, ground rows left out.
    const auto directByFeatures = [&](const Features& ft, const Features& fref, const Target& tg, const cv::Rect& roi,
                                      const cv::Mat& gray, int t) {
      Direct d;
      const cv::Point2f o(float(roi.x), float(roi.y));
      const cv::Point2f to = o - tg.tl;  // roi-local -> target-local
      std::vector<cv::Point2f> src, dst;  // roi-local -> roi-local
      for (const auto& [i, j] : matchFeatures(ft, fref, dro, radius, geometry::translation(to.x, to.y))) {
        src.push_back(ft.keypoints[i].pt);
        dst.push_back(fref.keypoints[j].pt - to);
      }
      std::vector<uchar> keepMatch(src.size(), 1);
      const cv::Rect local = roi - cv::Point(cvRound(tg.tl.x), cvRound(tg.tl.y));
      if (options.subpixel) refineMatches(gray, tg.gray(local), src, dst, keepMatch, 2.0);
      for (std::size_t q = 0; q < src.size(); ++q) {
        const cv::Point2f p = dst[q] + to;  // target-local
        const int dx = cvRound(p.x), dy = cvRound(p.y);
        if (!keepMatch[q] || dx < 0 || dy < 0 || dx >= tg.mask.cols || dy >= tg.mask.rows || !tg.mask.at<uchar>(dy, dx))
          continue;
        d.s2.push_back(src[q] + o);
        d.d2.push_back(p + tg.tl);
      }
      fit(d, t);
      return d;
    };
    // No descriptors: the target's corners in the overlap (ground masked) tracked into the
    // warped frame by pyramidal LK, deep enough to reach the matching radius, kept when
    // tracking back lands within half a pixel of where it started. The chained warp has
    // already undone the view change, so the two look alike up to the drift.
    const auto directByTracking = [&](const Target& tg, const cv::Rect& roi, const cv::Mat& gray, const cv::Mat& mask,
                                      int t) {
      Direct d;
      const cv::Rect local = roi - cv::Point(cvRound(tg.tl.x), cvRound(tg.tl.y));
      const cv::Mat refRoi = tg.gray(local);
      cv::Mat m;
      cv::bitwise_and(tg.mask(local), mask, m);
      std::vector<cv::Point2f> p0;
      cv::goodFeaturesToTrack(refRoi, p0, std::min(options.max_features, 3000), 0.01,
                              std::max(3.0, diag / 400.0), m, 7);
      if (static_cast<int>(p0.size()) < options.min_inliers) {
        d.why = "only " + std::to_string(p0.size()) + " corners to track";
        return d;
      }
      const int levels = std::clamp(static_cast<int>(std::ceil(std::log2(std::max(1.0, radius / 8.0)))), 2, 5);
      const cv::TermCriteria term(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
      std::vector<cv::Point2f> p1, pb;
      std::vector<uchar> st, sb;
      std::vector<float> err;
      cv::calcOpticalFlowPyrLK(refRoi, gray, p0, p1, st, err, {21, 21}, levels, term);
      pb = p0;
      cv::calcOpticalFlowPyrLK(gray, refRoi, p1, pb, sb, err, {21, 21}, levels, term, cv::OPTFLOW_USE_INITIAL_FLOW);
      const cv::Point2f o(float(roi.x), float(roi.y));
      for (std::size_t q = 0; q < p0.size(); ++q) {
        if (!st[q] || !sb[q]) continue;
        const cv::Point2f back = pb[q] - p0[q], move = p1[q] - p0[q];
        if (back.dot(back) > 0.25f || double(move.dot(move)) > radius * radius) continue;
        const int x = cvRound(p1[q].x), y = cvRound(p1[q].y);
        if (x < 0 || y < 0 || x >= mask.cols || y >= mask.rows || !mask.at<uchar>(y, x)) continue;
        d.s2.push_back(p1[q] + o);
        d.d2.push_back(p0[q] + o);
      }
      fit(d, t);
      return d;
    };
    // Frame t (warped into roi of the reference frame: gray, mask) against a target: ORB, and
    // when ORB's match is rejected, AKAZE, then tracking. Returns the accepted match (why
    // empty) or the ORB one with its reason; `method` names what registered it.
    const auto directMatch = [&](const Target& tg, const cv::Rect& roi, const cv::Mat& gray, const cv::Mat& mask,
                                 int t, const std::string& who, std::string& method) {
      Direct d = directByFeatures(detect(gray, mask, options), *tg.orb, tg, roi, gray, t);
      method = "orb";
      if (!d.why.empty() && options.wide_baseline_fallback) {
        // The oblique frames of an arc walk: their warp into the reference frame stretches them.
        checkBudget((6.0 + kAkazeBytesPerPixel) * double(size.area()) + 2.0 * kAkazeBytesPerPixel * double(roi.area()),
                    budget, nm[reg.kept[t]], "wide-baseline direct registration of frame " + std::to_string(reg.kept[t]));
        Direct w = directByFeatures(detect(gray, mask, wideOptions), tg.akaze(), tg, roi, gray, t);
        std::string m = "akaze";
        if (!w.why.empty()) {
          Direct k = directByTracking(tg, roi, gray, mask, t);
          ctx.log(LogLevel::Debug, who + " direct: orb " + d.why + "; akaze " + w.why + "; tracking " + k.why);
          w = std::move(k);
          m = "tracking";
        }
        if (w.why.empty()) {
          d = std::move(w);
          method = m;
          ++reg.direct_wide;
        }
      }
      return d;
    };
    // An accepted direct match: the correction composed onto t and the frames chained through it.
    const auto anchor = [&](const Direct& d, int t, int step, const std::string& who, const std::string& how,
                            bool quiet) {
      const Estimate& e = d.e;
      const double moved = d.moved;
      // Within the refinement's reach the chain already agrees with the reference frame: a
      // homography fitted to the overlap alone extrapolates worse to the rest of the frame than
      // the chain does, so only drift the refinement cannot correct is corrected here (the
      // frame still counts as anchored).
      if (moved > 2.0 * options.refine_max_shift_px)
        for (int u = t; u >= 0 && u < K; u -= step)
          reg.to_reference[u] = geometry::normalized(e.H * reg.to_reference[u]);
      reg.direct_shift_px[t] = moved;
      reg.direct_inliers[t] = e.inliers;
      ++reg.direct_registered;
      const std::string msg = who + " registered directly to " + how + ": " + std::to_string(e.inliers) +
                              " inliers of " + std::to_string(d.s2.size()) + ", moved " + std::to_string(moved) + " px";
      if (quiet)
        ctx.log(LogLevel::Debug, msg);
      else
        ctx.info(msg);
    };
    Target refTarget;
    refTarget.gray = fr.gray;
    refTarget.mask = refMask;
    refTarget.orb = &fr;
    refTarget.akaze = wideReference;
    std::vector<int> order;
    for (int t = ref + 1; t < K; ++t) order.push_back(t);
    for (int t = ref - 1; t >= 0; --t) order.push_back(t);
    for (int t : order) {
      ctx.throwIfCancelled();
      const int step = t > ref ? -1 : 1;
      const std::string who = "frame " + std::to_string(reg.kept[t]) + " (" + nm[reg.kept[t]] + ")";
      const cv::Rect roi = toRect(geometry::mappedBounds(reg.to_reference[t], size)) & frameRect;
      if (roi.area() < options.direct_min_overlap * size.area()) {
        ctx.info(who + ": too little overlap with the reference frame for direct registration");
        continue;
      }
      cv::Mat gray, mask;
      warpInto(kf[t], reg.to_reference[t], roi, gray, mask);
      std::string method;
      const Direct d = directMatch(refTarget, roi, gray, mask, t, who, method);
      if (!d.why.empty()) {
        ctx.info(who + " not registered directly to the reference frame: " + d.why);
        continue;
      }
      anchor(d, t, step, who, "the reference frame (" + method + ")", method == "orb");
    }
    // Frames the reference frame cannot anchor (the oblique ends of an arc walk see it at a
    // grazing angle, or hardly at all) are matched against their anchored neighbour toward the
    // reference instead, both warped into the reference frame: the neighbour's warp already
    // sits on the reference's plane, and the two views are alike (adjacent in the walk), so the
    // drift left is one pair's, and the dominant-plane search (most coverage) pins the frame to
    // the plane the neighbour was pinned to. Outward, so a frame so anchored anchors the next.
    if (options.anchor_to_neighbours) {
      for (int t : order) {
        ctx.throwIfCancelled();
        const int step = t > ref ? -1 : 1;
        const int n = t + step;
        if (reg.direct_shift_px[t] >= 0.0 || n == ref || reg.direct_shift_px[n] < 0.0) continue;
        const std::string who = "frame " + std::to_string(reg.kept[t]) + " (" + nm[reg.kept[t]] + ")";
        const cv::Rect roi = toRect(geometry::mappedBounds(reg.to_reference[t], size)) &
                             toRect(geometry::mappedBounds(reg.to_reference[n], size));
        if (roi.area() < options.direct_min_overlap * size.area()) continue;
        // Two warps with their masks and the detector's temporaries, ~8 bytes a pixel.
        checkBudget(6.0 * double(size.area()) + 8.0 * double(roi.area()), budget, nm[reg.kept[t]],
                    "registering frame " + std::to_string(reg.kept[t]) + " to its anchored neighbour (a " +
                        std::to_string(roi.width) + "x" + std::to_string(roi.height) + " warp)");
        Target tg;
        warpInto(kf[n], reg.to_reference[n], roi, tg.gray, tg.mask);
        if (reg.ground_row > 0 && reg.ground_row - roi.y < roi.height)
          tg.mask.rowRange(std::max(0, reg.ground_row - roi.y), roi.height).setTo(0);
        tg.tl = cv::Point2f(float(roi.x), float(roi.y));
        const Features fn = detect(tg.gray, tg.mask, options);
        tg.orb = &fn;
        Features fnWide;
        bool fnWideDone = false;
        tg.akaze = [&]() -> const Features& {
          if (!fnWideDone) {
            fnWide = detect(tg.gray, tg.mask, wideOptions);
            fnWideDone = true;
          }
          return fnWide;
        };
        cv::Mat gray, mask;
        warpInto(kf[t], reg.to_reference[t], roi, gray, mask);
        std::string method;
        const Direct d = directMatch(tg, roi, gray, mask, t, who, method);
        if (!d.why.empty()) {
          ctx.info(who + " not registered to its anchored neighbour " + std::to_string(reg.kept[n]) + " either: " +
                   d.why);
          continue;
        }
        anchor(d, t, step, who, "the reference frame's plane through frame " + std::to_string(reg.kept[n]) + " (" +
                                    nm[reg.kept[n]] + ", " + method + ")", false);
        ++reg.direct_via_neighbour;
      }
    }
    ctx.info(std::to_string(reg.direct_registered) + " of " + std::to_string(K - 1) +
             " frames registered directly to the reference frame" +
             (reg.ground_row > 0 ? " (ground masked from row " + std::to_string(reg.ground_row) + ")" : ""));
    // Off-axis frames the reference frame could not anchor: their chained homography carries
    // the drift of every pair between them and the reference, and ghosts the median (§4.1.2
    // takes the median of registered timelines) — drop them, naming the reason.
    if (options.max_unanchored_perspective > 0.0) {
      // Only from the ends of the walk inward (the pairs (i, i+1) stay a chain): an
      // unanchored frame between anchored ones is held by them through the refinement.
      const auto unanchored = [&](int t) {
        return t != ref && reg.direct_shift_px[t] < 0.0 &&
               perspectiveRatio(reg.to_reference[t], size) > options.max_unanchored_perspective;
      };
      std::vector<int> drop;
      for (int t = 0; t < ref && unanchored(t); ++t) drop.push_back(t);
      for (int t = K - 1; t > ref && unanchored(t); --t) drop.push_back(t);
      if (!drop.empty() && K - static_cast<int>(drop.size()) >= 2) {
        for (int t : drop) {
          char why[200];
          std::snprintf(why, sizeof why,
                        "off-axis view (perspective ratio %.2f > %.2f) that does not register directly to "
                        "the reference frame %d: its chained homography is not trusted",
                        perspectiveRatio(reg.to_reference[t], size), options.max_unanchored_perspective,
                        reg.kept[ref]);
          reg.dropped.push_back({reg.kept[t], nm[reg.kept[t]], why});
          ctx.warn("dropped frame " + std::to_string(reg.kept[t]) + " (" + nm[reg.kept[t]] + "): " + why);
        }
        std::sort(reg.dropped.begin(), reg.dropped.end(),
                  [](const DroppedFrame& x, const DroppedFrame& y) { return x.index < y.index; });
        dropKept(reg, drop);
      }
    }
    reg.rms_refined_px = chainResidual(reg, &reg.frame_rms_px);
  }
  return reg;
}

}  // namespace fl::mosaic
