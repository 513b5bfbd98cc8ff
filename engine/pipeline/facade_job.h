#pragma once
// The facade job (thesis ch. 6): from one facade photo to its semantics, the same entry point
// for the CLI (`facade` and the single-step `segment`, `complete`, `scrub`) and the editor.
//   rectify (optional, §5.3.1) -> lattice discovery (ch. 5) -> wall segmentation and facade
//   extent (§6.3) -> lattice completion (§6.1) -> split-grammar parse of the windows (§6.2) ->
//   foreground scrub on lattice-aligned tiles (§6.4).
// Chapter 6 works in the rectified frame (semantics/frame.h): with a rectification every stage
// after discovery runs on the rectified image; masks and windows are mapped back to the image.
//
// A photo is never refused for what it shows: a stage whose input is missing or unusable (no
// lattice, one row of windows, too few tiles) is skipped with its reason, and the later stages
// run on what there is — the wall is then segmented without windows and scrubbed on a plain
// wall tiling (see FacadeJobOptions). `strict` turns a skipped stage back into the InputError
// (the single-step commands, whose one stage is the point).
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/rectify.h"
#include "engine/grammar/parser.h"
#include "engine/lattice/lattice.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/frame.h"
#include "engine/semantics/scrub.h"
#include "engine/semantics/wall.h"
#include "engine/semantics/wall_evidence.h"

namespace fl::pipeline {

struct FacadeJobOptions {
  // Which stages run. `facade` runs them all; the single-step commands a subset on given windows.
  bool rectify = false;    // §5.3.1: estimate a rectification (vanishing points) first
  bool rectified = false;  // the input is already rectified: lattice τ_θ = 0.1 (§5.3.1)
  bool discover = true;    // ch. 5 lattice discovery; off: FacadeJobInput::windows are used
  bool segment = true;     // §6.3 wall and extent (off: FacadeJobInput::wall_mask, or none)
  bool complete = true;    // §6.1
  bool parse = true;       // §6.2
  bool scrub = true;       // §6.4
  bool strict = false;     // a stage that cannot run is an InputError instead of a skip
  geometry::RectifyOptions rectify_options;
  lattice::LatticeOptions lattice;
  semantics::WallOptions wall;
  semantics::CompletionOptions completion;  // §6.1: adaptive (per floor) by default
  grammar::ParseOptions parse_options;
  semantics::ScrubOptions scrub_options;    // §6.4: PPCA, 8 bases
  // No lattice to tile by: square tiles over the extent, this many per row (beyond §6.4; a
  // plain wall repeats at any period). 0 = no scrub without a lattice.
  int wall_tiles_across = 6;
  // The learned wall prior (FacadeJobInput::wall_evidence) seeds and gates §6.3's GMM; off:
  // the thesis's wall model alone (band around the windows).
  bool learned_wall = true;
  std::uint64_t seed = 1;  // every stochastic stage (EM, MCMC, PPCA samples) takes this seed
  void Check() const;
};

struct FacadeJobInput {
  cv::Mat image;                                     // 8-bit grey or colour photo
  std::vector<semantics::Quad> windows;              // given windows (image coords) when !discover
  std::optional<geometry::Rectification> rectification;  // a known rectification (editor, lattice.json)
  cv::Mat wall_mask;   // a known wall (CV_8U, image pixels) used instead of segmenting
  cv::Rect extent_frame;  // with wall_mask: its extent in the frame (empty: read from the mask)
  cv::Mat wall_prior;  // optional CV_32F per-pixel wall probability, frame pixels (WallOptions::prior_*)
  // The learned wall model the prior is predicted with (on the frame) when wall_prior is empty.
  std::shared_ptr<const semantics::WallEvidence> wall_evidence;
};

// One stage as it went: ran, or skipped and why; its times and numbers.
struct FacadeStageReport {
  std::string name;      // rectify | lattice | segment | complete | parse | scrub
  bool ran = false;
  std::string skipped;   // why not (empty when it ran or was not asked for)
  double wall_ms = 0, cpu_ms = 0;
  nlohmann::json numbers = nlohmann::json::object();
};

struct FacadeJobResult {
  semantics::SemanticsFrame frame;                 // the frame's image; boxes of the input windows
  std::optional<lattice::LatticeResult> lattice;   // when discovery ran
  std::vector<semantics::Quad> windows;            // input windows (discovered or given), image coords
  // §6.3, in the frame; `wall_mask`, `extent`: the same in image pixels.
  bool have_wall = false;
  semantics::WallResult wall;
  cv::Mat wall_prior;  // the learned wall likelihood the segmentation used (frame, CV_32F; empty: none)
  cv::Mat wall_mask;
  cv::Rect extent;
  // §6.1, in the frame; CompletedWindow::source indexes `windows`.
  bool completed = false;
  semantics::CompletionResult completion;
  // Every window after completion (the input windows when completion did not run), image
  // coordinates and frame boxes, and which input window each is (-1: inferred).
  std::vector<semantics::Quad> all_windows;
  std::vector<cv::Rect2d> all_boxes;
  std::vector<int> all_source;
  // §6.2 on the frame's image (quads: parse_quads, frame coordinates; all windows).
  bool parsed = false;
  grammar::ParseResult parse;
  std::vector<semantics::Quad> parse_quads;
  // §6.4 on the frame's image. Not scrubbed: clean = the frame's image, no outliers.
  bool scrubbed = false;
  bool scrub_wall_tiles = false;  // tiled as a plain wall (no lattice)
  semantics::ScrubResult scrub;
  std::vector<FacadeStageReport> stages;  // in order, the ones asked for
  std::vector<std::string> warnings;      // one line per skipped stage or fallback
  const FacadeStageReport* stage(const std::string& name) const;
  // {"<stage>": {"ran", "skipped"?, "wall_ms", "cpu_ms", numbers...}}
  nlohmann::json stagesJson() const;
  // [{"stage", "reason"}] of the skipped stages.
  nlohmann::json skippedJson() const;
};

// Throws InputError for an unusable image (empty, not 8-bit), OptionError for bad options,
// Cancelled on stop; with options.strict, InputError for a stage that cannot run.
FacadeJobResult runFacadeJob(const FacadeJobInput& input, const FacadeJobOptions& options,
                             const JobContext& ctx = JobContext());

}  // namespace fl::pipeline
