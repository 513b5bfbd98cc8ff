#pragma once
// View planning around a building (§3.1.3–3.1.4): GOODNESSGREEDY guard selection over uniform
// samples with perimeter goodness buckets, then a tour through the guards on a visibility
// roadmap (all-pairs shortest paths, MST traversal heuristics, Catmull–Rom smoothing that
// stays out of buildings), compared with a 2-opt-improved tour.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/aerial/goodness.h"
#include "engine/aerial/scene.h"
#include "engine/core/job.h"

namespace fl::aerial {

enum class PlanMethod {
  Greedy,    // GOODNESSGREEDY over uniform samples, then the roadmap tour §3.1.3–3.1.4
  Particle,  // online particle-filter-like planner: guards in driving order §3.1.4
};

struct PlanOptions {
  ViewOptions view;
  PlanMethod method = PlanMethod::Greedy;
  int particles = 300;             // particle planner: Gaussian samples per step §3.1.5
  double particle_variance = 150;  // m² §3.1.5
  // Stuck detector: after this many steps without any new goodness the planner jumps to the
  // uniform sample with the most unmet goodness (random walks before that).
  int stuck_steps = 15;
  double grid = 5.0;    // one uniform sample per grid × grid m cell §3.1.5
  double bucket = 2.0;  // perimeter bucket width, metres §3.1.5
  // Total goodness (sum of deposited ray goodnesses) each bucket must reach §3.1.3. The thesis
  // gives no value; 1.0 = one orthogonal, well-framed ray's worth.
  double bucket_threshold = 1.0;
  int max_guards = 1000;
  double vertex_offset = 0.5;  // roadmap building vertices are pushed this far outward (m)
  int smoothing_samples = 8;   // Catmull–Rom points per path segment §3.1.4
  std::uint64_t seed = 0;      // jitter of the uniform samples inside their cells
  void Check() const;
};

struct Guard {
  cv::Point2d position;
  double heading_deg = 0.0;       // best θ-wide camera heading, degrees clockwise from north
  double goodness = 0.0;          // Γ(q) over all rays toward the building
  double window_goodness = 0.0;   // mean ray goodness inside the chosen θ window
  double gain = 0.0;              // unmet goodness this guard added when it was picked
  int pick = 0;                   // order in which GOODNESSGREEDY picked it
  // What this guard deposited into the perimeter buckets (bucket, goodness), bucket-sorted:
  // the plan's buckets are their sum (the route preview lights them up guard by guard).
  std::vector<std::pair<int, double>> deposits;
};

struct Tour {
  std::vector<int> order;             // guard indices, visiting order (open path)
  std::vector<cv::Point2d> path;      // roadmap polyline through the guards (raw)
  std::vector<cv::Point2d> smoothed;  // Catmull–Rom curve, checked to stay out of buildings
  double length = 0.0;                // raw path length, metres
  double smoothed_length = 0.0;
  int smoothing_fallbacks = 0;        // segments kept straight because the spline entered a building
};

struct BuildingPlan {
  std::string id;
  int building = -1;
  std::vector<Guard> guards;       // in pick order
  std::vector<double> buckets;     // deposited goodness per bucket
  double bucket_width = 0.0;       // actual width (perimeter / bucket count)
  double threshold = 0.0;
  double fraction_covered = 0.0;   // buckets whose total reached the threshold
  // Neighbours: a bucket no candidate position (outside every building, within d_max) can
  // reach with its threshold's worth of goodness — a wall shared with the next house, or one
  // a neighbour blocks — cannot be covered by any plan. `reachable` marks the others.
  std::vector<char> reachable;
  double fraction_visible_covered = 0.0;  // covered buckets among the reachable ones
  double blocked_length_m = 0.0;          // perimeter length of the unreachable buckets
  int samples = 0;                 // candidate viewing positions
  int random_steps = 0;            // particle planner: steps without a new guard
  int stuck_escapes = 0;           // particle planner: jumps made by the stuck detector
  Tour tour;                       // heuristic MST traversal (§3.1.4)
  Tour tour_2opt;                  // the same guards, 2-opt improved
  double seconds_guards = 0.0, seconds_tour = 0.0;
};

// Plans one building of the scene. Throws InputError("<id>", "no reachable view ...") when no
// sample position sees the building.
BuildingPlan planBuilding(const Scene& scene, int building, const PlanOptions& options,
                          const JobContext& ctx);

// The goodness a viewing position q deposits into building `building`'s perimeter buckets —
// every ray of a turn that sees it, binned by where it hits the perimeter (from vertex 0,
// `buckets` equal widths), as GOODNESSGREEDY counts a sample (§3.1.3). Bucket-sorted.
std::vector<std::pair<int, double>> bucketDeposits(const Scene& scene, int building,
                                                   const cv::Point2d& q, const ViewOptions& view,
                                                   int buckets);

// Visiting order through points with the given symmetric distance matrix: the MST traversal
// of §3.1.4 (start at the node maximising tree height; children shortest-to-tallest subtree).
std::vector<int> mstTraversal(const std::vector<std::vector<double>>& dist);
// 2-opt improvement of an open path order (segment reversals until none shortens it).
std::vector<int> twoOpt(std::vector<int> order, const std::vector<std::vector<double>>& dist);
double pathLength(const std::vector<int>& order, const std::vector<std::vector<double>>& dist);
// Centripetal Catmull–Rom through `points`, `samples` points per segment.
std::vector<cv::Point2d> catmullRom(const std::vector<cv::Point2d>& points, int samples);
double polylineLength(const std::vector<cv::Point2d>& pts);

}  // namespace fl::aerial
