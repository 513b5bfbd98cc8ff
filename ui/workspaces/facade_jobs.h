#pragma once
// The Facade workspace's job bodies (ch. 5-6), free of Qt types: what runs on the worker for
// Find Windows, Find Windows Like This, Re-solve and the ch. 6 stages. Each takes plain values
// copied on the GUI thread and returns the value one undo command applies; the workspace
// (facade_workspace*.cpp) only wires them to actions, the JobRunner and the document.
#include <array>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/rectify.h"
#include "engine/lattice/lattice.h"
#include "engine/lattice/mcmc.h"
#include "engine/lattice/window_evidence.h"
#include "engine/pipeline/facade_job.h"
#include "ui/documents/facade_document.h"

namespace fl::ui::jobs {

using Quads = std::vector<std::array<cv::Point2d, 4>>;

// --- Chapter 5 ---------------------------------------------------------------------------

// The lattice job: tokens (published as the job's preview) then the MRF + MCMC grouping; with
// a rectification on the rectified image (§5.3.1), coordinates mapped back to the image.
lattice::EditableLattice discover(const cv::Mat& image, const fl::lattice::LatticeOptions& o, const fl::JobContext& ctx,
                       const std::optional<fl::geometry::Rectification>& rect = std::nullopt);

// "Find Windows Like This" (§5.4): the NCC tokens of the user's window box and their lattice,
// through the engine's own entry (discoverLattice with the NCC tokenizer and the patch, what
// `facadelab-cli lattice --tokenizer ncc --patch x,y,w,h` runs). `box` is in image pixels.
lattice::EditableLattice discoverLike(const cv::Mat& image, fl::lattice::LatticeOptions o, const cv::Rect& box,
                           const fl::JobContext& ctx,
                           const std::optional<fl::geometry::Rectification>& rect = std::nullopt);

// The installed window model (findWindowModel, as `facadelab-cli lattice` uses by default),
// loaded once per process. Null when none is installed or it cannot be read; `problem` says why.
std::shared_ptr<const fl::lattice::WindowModel> defaultWindowModel(std::string* problem);

// The options a lattice job runs with: the learned tokenizer without a model gets the installed
// one; when there is none it runs the thesis's §5.3.1 rectangles instead and `fallback` gets the
// reason (the caller says so: a Find Windows that quietly changed its tokens would mislead).
fl::lattice::LatticeOptions withWindowModel(fl::lattice::LatticeOptions o, std::string* fallback);

// Re-solve's chain, written by the MCMC observer on the worker, read by a GUI timer.
struct LiveFeed {
  std::mutex mutex;
  std::vector<fl::lattice::EdgeRef> edges;
  std::vector<double> trace;
  int iteration = 0, iterations = 0, accepted = 0;
  double log_posterior = 0, best_log_posterior = 0;
  bool fresh = false;
};

// Re-solve's cached lattice graph (interactive: re-solve <= 0.3 s): pair terms and E_scores of
// the discovery's tokens, built by the first re-solve and reused while the tokens, the image and
// the model options stay the same (engine LatticeSolver; edits are applied to a copy).
struct GraphCache {
  std::mutex mutex;
  std::shared_ptr<const fl::lattice::LatticeGraph> graph;
  std::vector<fl::lattice::Token> tokens;
  long long image_key = 0;
};

// Re-solve: §5.3's MCMC from the current edges with the edits held fixed (after additions only
// the links near the edits are re-decided: engine/lattice/local_resolve.h). The chain's state
// goes to `feed` (~30 Hz, the MAP last).
lattice::EditableLattice resolve(const cv::Mat& image, const fl::lattice::LatticeOptions& o, const lattice::EditableLattice& cur,
                      long long imageKey, GraphCache& cache, LiveFeed& feed, const fl::JobContext& ctx);

// --- Chapter 6 ---------------------------------------------------------------------------

struct WallOut {
  cv::Mat mask;               // image pixels
  cv::Rect extent;            // image pixels
  cv::Rect extent_rectified;  // rectified pixels (segmented on the rectified image), else empty
  int components = 0;
  cv::Mat prior;              // the learned wall likelihood in the frame (FacadeSemantics::wall_prior)
};

// The wall of a ch. 6 job run, in image pixels (and the extent in the rectified frame, if any).
WallOut wallOut(const fl::pipeline::FacadeJobResult& r);
void applyWall(FacadeSemantics& s, const WallOut& w);
// The semantics' wall if it fits an image of `size` (a project restored against another image
// has a mask of the wrong size: it is not used).
bool wallFits(const FacadeSemantics& s, const cv::Size& size);

// The ch. 6 job (engine/pipeline/facade_job) on the given windows, in the rectified frame if
// there is one: the same code the CLI's `facade`, `segment`, `complete` and `scrub` run, with
// the shipped wall model. The stages asked for are strict: one that cannot run is the error.
fl::pipeline::FacadeJobResult runStages(const cv::Mat& image, const Quads& quads,
                                        const std::optional<fl::geometry::Rectification>& rect,
                                        fl::pipeline::FacadeJobOptions o, const fl::JobContext& ctx,
                                        const cv::Mat& wallMask = cv::Mat(), const cv::Rect& extentFrame = cv::Rect(),
                                        const cv::Mat& wallPrior = cv::Mat());
// The semantics' learned wall prior if it was computed in the frame a job on this image and
// rectification runs in (else empty: the job predicts it again).
cv::Mat wallPriorFits(const FacadeSemantics& s, const cv::Size& imageSize);

// Where Find Bricks measures the spectra (§5.2 fails on scenes with more than one texture
// region): the segmented wall if there is one (`onWall`), else the image without `windows`
// (each grown by 3 px for its frame), else the whole image (empty mask).
cv::Mat brickWallMask(const FacadeSemantics& s, bool onWall, const Quads& windows, const cv::Size& size);

}  // namespace fl::ui::jobs
