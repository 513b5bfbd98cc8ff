#include "engine/pipeline/facade_job.h"

#include <algorithm>
#include <chrono>
#include <ctime>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::pipeline {


void FacadeJobOptions::Check() const {
  if (rectify) rectify_options.Check();
  if (discover) lattice.Check();
  if (segment) wall.Check();
  if (complete) completion.Check();
  if (parse) parse_options.Check();
  if (scrub) scrub_options.Check();
  require(wall_tiles_across >= 0 && wall_tiles_across <= 64, "wall_tiles_across", "must be in [0, 64]");
}

const FacadeStageReport* FacadeJobResult::stage(const std::string& name) const {
  for (const auto& s : stages)
    if (s.name == name) return &s;
  return nullptr;
}

nlohmann::json FacadeJobResult::stagesJson() const {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& s : stages) {
    nlohmann::json e = s.numbers;
    e["ran"] = s.ran;
    if (!s.skipped.empty()) e["skipped"] = s.skipped;
    e["wall_ms"] = s.wall_ms;
    e["cpu_ms"] = s.cpu_ms;
    j[s.name] = e;
  }
  return j;
}

nlohmann::json FacadeJobResult::skippedJson() const {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& s : stages)
    if (!s.ran && !s.skipped.empty()) j.push_back({{"stage", s.name}, {"reason", s.skipped}});
  return j;
}

namespace {

// Wall-clock and process-CPU time of one stage (the machine may be shared: both).
class StageClock {
 public:
  explicit StageClock(FacadeStageReport& r) : r_(r), wall_(std::chrono::steady_clock::now()), cpu_(std::clock()) {}
  ~StageClock() {
    r_.wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall_).count();
    r_.cpu_ms = 1000.0 * static_cast<double>(std::clock() - cpu_) / CLOCKS_PER_SEC;
  }
  StageClock(const StageClock&) = delete;
  StageClock& operator=(const StageClock&) = delete;

 private:
  FacadeStageReport& r_;
  std::chrono::steady_clock::time_point wall_;
  std::clock_t cpu_;
};

std::string reason(const Error& e) { return e.where().empty() ? e.message() : e.where() + " " + e.message(); }

}  // namespace

FacadeJobResult runFacadeJob(const FacadeJobInput& in, const FacadeJobOptions& options, const JobContext& ctx) {
  // Every stage takes the job's seed (same seed, same output).
  FacadeJobOptions o = options;
  o.lattice.mcmc.seed = o.wall.seed = o.parse_options.seed = o.scrub_options.seed = o.rectify_options.seed = o.seed;
  if (o.rectified) o.lattice.rectangles.tau_theta = o.lattice.rectified_tau_theta;  // §5.3.1
  o.Check();
  const cv::Mat& image = in.image;
  if (image.empty()) throw InputError("image", "is empty");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw InputError("image", "must be 8-bit grey or colour");
  if (!in.wall_mask.empty() && (in.wall_mask.type() != CV_8U || in.wall_mask.size() != image.size()))
    throw InputError("wall mask", "must be an 8-bit mask of the image's size");

  ctx.throwIfCancelled();
  FacadeJobResult res;
  auto warn = [&](const std::string& w) {
    res.warnings.push_back(w);
    ctx.warn(w);
  };
  // A stage that cannot run: recorded (and warned about), or the error itself when strict.
  auto skip = [&](FacadeStageReport& s, const std::string& why) {
    if (o.strict) throw InputError(s.name == "lattice" ? "image" : "lattice", why);
    s.skipped = why;
    warn(s.name + " skipped: " + why);
  };
  auto newStage = [&](const std::string& name) -> FacadeStageReport& {
    res.stages.push_back({});
    res.stages.back().name = name;
    return res.stages.back();
  };

  // 0. Rectification (§5.3.1), estimated or given.
  std::optional<geometry::Rectification> rect = in.rectification;
  if (o.rectify && !rect) {
    FacadeStageReport& s = newStage("rectify");
    StageClock clock(s);
    ctx.setProgress(0.0, "rectify");
    try {
      rect = geometry::estimateRectification(image, o.rectify_options, ctx.sub(0.0, 0.05));
      s.ran = true;
      s.numbers["segments"] = rect->segments;
      s.numbers["metric"] = rect->metric;
      s.numbers["size"] = {rect->size.width, rect->size.height};
    } catch (const InputError& e) {
      if (o.strict) throw;
      skip(s, reason(e));
    }
  }

  // 1. Lattice discovery (ch. 5), or the given windows.
  if (o.discover) {
    FacadeStageReport& s = newStage("lattice");
    StageClock clock(s);
    ctx.setProgress(0.05, "lattice discovery");
    try {
      res.lattice = rect ? lattice::discoverLatticeRectified(image, *rect, o.lattice, {}, ctx.sub(0.05, 0.45))
                         : lattice::discoverLattice(image, o.lattice, {}, ctx.sub(0.05, 0.45));
      for (const auto& w : res.lattice->windows) res.windows.push_back(w.quad);
      s.ran = true;
      s.numbers["tokens"] = res.lattice->tokens;
      s.numbers["windows"] = res.lattice->windows.size();
      s.numbers["lattices"] = res.lattice->lattices.size();
      if (res.windows.size() < 2)
        warn("lattice: " + std::to_string(res.windows.size()) +
                               " window(s) found, no lattice; the wall is segmented and scrubbed without one" +
                               (res.lattice->message.empty() ? std::string() : " (" + res.lattice->message + ")"));
    } catch (const InputError& e) {
      if (o.strict) throw;
      skip(s, reason(e));
    }
  } else {
    res.windows = in.windows;
  }
  ctx.throwIfCancelled();
  res.frame = semantics::semanticsFrame(image, res.windows, rect);
  const semantics::SemanticsFrame& f = res.frame;
  const cv::Size fsize = f.image.size();
  const bool haveLattice = f.boxes.size() >= 2;
  const std::string noLattice =
      std::to_string(f.boxes.size()) + " window(s)" + (f.rectified() ? " inside the rectified image" : "") +
      "; a lattice needs at least 2";

  // 2. Wall and extent (§6.3), trained around the windows (without a lattice: see segmentWall).
  cv::Rect extentFrame;
  if (!in.wall_mask.empty()) {
    res.wall.mask = semantics::maskToFrame(in.wall_mask, f);
    extentFrame = !in.extent_frame.empty() ? in.extent_frame
                                           : semantics::facadeExtent(res.wall.mask, f.boxes, o.wall.extent_threshold);
    res.wall.extent = extentFrame;
    res.have_wall = true;
    // Completion places inferred windows only where the learned wall likelihood says wall: a
    // known wall mask (the editor's Segment Wall, then Complete Lattice) must not drop that check,
    // or the editor infers windows the CLI rejects on the same lattice and wall.
    if (o.complete && haveLattice && o.learned_wall) {
      res.wall_prior = in.wall_prior;
      if (res.wall_prior.empty() && in.wall_evidence && !in.wall_evidence->empty()) {
        ctx.setStage("learned wall prior");
        res.wall_prior = in.wall_evidence->predict(f.image);
      }
    }
  } else if (o.segment) {
    FacadeStageReport& s = newStage("segment");
    StageClock clock(s);
    ctx.setProgress(0.45, "wall segmentation");
    const JobContext sc = ctx.sub(0.45, 0.6);
    cv::Mat prior;
    if (o.learned_wall) {
      prior = in.wall_prior;
      if (prior.empty() && in.wall_evidence && !in.wall_evidence->empty()) {
        ctx.setStage("learned wall prior");
        prior = in.wall_evidence->predict(f.image);
      }
    }
    res.wall_prior = prior;
    try {
      try {
        res.wall = semantics::segmentWall(f.image, f.boxes, o.wall, sc, prior);
      } catch (const InputError& e) {
        if (o.strict || !haveLattice) throw;
        // A lattice that leaves no band (windows touching each other): segment without it.
        warn("segment: " + reason(e) + "; segmented without the windows");
        res.wall = semantics::segmentWall(f.image, {}, o.wall, sc, prior);
      }
      res.have_wall = true;
      extentFrame = res.wall.extent;
      s.ran = true;
      s.numbers["components"] = res.wall.gmm.size();
      s.numbers["wall_component"] = res.wall.wall_component;
      s.numbers["wall_fraction"] = cv::countNonZero(res.wall.mask) / static_cast<double>(fsize.area());
      s.numbers["windows_used"] = haveLattice ? f.boxes.size() : 0;
      s.numbers["seed"] = res.wall.used_prior ? "prior" : res.wall.centre_seed ? "image centre" : "window band";
      if (res.wall.prior_confidence >= 0) {
        s.numbers["prior_confidence"] = res.wall.prior_confidence;
        s.numbers["used_prior"] = res.wall.used_prior;
      }
    } catch (const InputError& e) {
      if (o.strict) throw;
      skip(s, reason(e));
    }
  }
  if (res.have_wall) {
    res.wall_mask = semantics::maskToImage(res.wall.mask, f);
    res.extent = semantics::rectToImage(extentFrame, f);
  }
  ctx.throwIfCancelled();

  // 3. Completion (§6.1) inside the extent, not on plain wall.
  for (std::size_t i = 0; i < f.boxes.size(); ++i) {
    res.all_boxes.push_back(f.boxes[i]);
    res.all_source.push_back(f.source[i]);
    res.all_windows.push_back(res.windows[static_cast<std::size_t>(f.source[i])]);
  }
  if (o.complete) {
    FacadeStageReport& s = newStage("complete");
    StageClock clock(s);
    ctx.setProgress(0.6, "completion");
    if (!haveLattice) {
      skip(s, noLattice);
    } else {
      try {
        const std::optional<cv::Rect2d> ext =
            res.have_wall ? std::optional<cv::Rect2d>(cv::Rect2d(extentFrame)) : std::nullopt;
        // Beyond §6.1: inferred windows only on the learned wall, each checked against the learned
        // window evidence (its confidence). The lattice's heatmap is in image coordinates: in a
        // rectified frame the window model is run again on the frame's image.
        semantics::CompletionEvidence ev;
        if (res.wall_prior.size() == fsize) ev.wall_prior = res.wall_prior;
        if (res.lattice && res.lattice->heatmap && !f.rectified())
          ev.heat = res.lattice->heatmap;
        else if (o.lattice.window_model)
          ev.heat = std::make_shared<const lattice::WindowHeatmap>(o.lattice.window_model->heatmap(f.image, o.lattice.evidence, ctx));
        res.completion =
            semantics::completeLattice(f.boxes, fsize, o.completion, ext, res.have_wall ? res.wall.mask : cv::Mat(), ev);
        res.completed = true;
        res.all_boxes.clear(), res.all_source.clear(), res.all_windows.clear();
        for (auto& w : res.completion.windows) {
          if (w.source >= 0) w.source = f.source[static_cast<std::size_t>(w.source)];  // an input window
          res.all_boxes.push_back(w.rect);
          res.all_source.push_back(w.source);
          res.all_windows.push_back(w.source >= 0 ? res.windows[static_cast<std::size_t>(w.source)]
                                                  : semantics::quadToImage(semantics::quadOf(w.rect), f));
        }
        s.ran = true;
        s.numbers["discovered"] = f.boxes.size();
        s.numbers["inferred"] = res.completion.inferred;
        s.numbers["rows"] = res.completion.grid.rows;
        s.numbers["cols"] = res.completion.grid.cols;
        s.numbers["tiers"] = res.completion.tiers;
        s.numbers["rejected_outside_extent"] = res.completion.rejected_extent;
        s.numbers["rejected_plain_wall"] = res.completion.rejected_wall;
        s.numbers["rejected_off_wall"] = res.completion.rejected_off_wall;
        s.numbers["rejected_low_evidence"] = res.completion.rejected_evidence;
        s.numbers["window_evidence"] = ev.heat != nullptr;
        s.numbers["mode"] = semantics::toString(o.completion.mode);
      } catch (const InputError& e) {
        if (o.strict) throw;
        skip(s, reason(e));
      }
    }
  }
  ctx.throwIfCancelled();

  // 4. Split-grammar parse (§6.2). The gradient statistics come from the input windows only (an
  //    inferred window is, by construction, covered by something); the tree applies to all.
  if (o.parse) {
    FacadeStageReport& s = newStage("parse");
    StageClock clock(s);
    ctx.setProgress(0.62, "split-grammar parse");
    if (!haveLattice) {
      skip(s, noLattice);
    } else {
      std::vector<semantics::Quad> inputQuads;
      for (std::size_t i = 0; i < f.boxes.size(); ++i)
        inputQuads.push_back(f.rectified() ? semantics::quadOf(f.boxes[i]) : res.windows[static_cast<std::size_t>(f.source[i])]);
      try {
        res.parse = grammar::parseWindows(f.image, inputQuads, o.parse_options, {}, ctx.sub(0.62, 0.8));
        res.parsed = true;
        for (std::size_t i = 0; i < res.all_boxes.size(); ++i)
          res.parse_quads.push_back(!f.rectified() && res.all_source[i] >= 0
                                        ? res.windows[static_cast<std::size_t>(res.all_source[i])]
                                        : semantics::quadOf(res.all_boxes[i]));
        s.ran = true;
        s.numbers["partitions"] = o.parse_options.partitions;
        s.numbers["accepted"] = res.parse.accepted;
        s.numbers["iterations"] = res.parse.iterations;
      } catch (const InputError& e) {
        if (o.strict) throw;
        skip(s, reason(e));
      }
    }
  }
  ctx.throwIfCancelled();

  // 5. Foreground scrub (§6.4) on tiles aligned with the (completed) haveLattice; without one, on a
  //    plain-wall tiling of the extent.
  if (o.scrub) {
    FacadeStageReport& s = newStage("scrub");
    StageClock clock(s);
    ctx.setProgress(0.8, "scrub (" + semantics::toString(o.scrub_options.method) + ")");
    const JobContext sc = ctx.sub(0.8, 1.0);
    std::string latticeWhy = noLattice;
    if (haveLattice) {
      try {
        res.scrub = semantics::scrubFacade(f.image, res.all_boxes, o.scrub_options, sc);
        res.scrubbed = true;
      } catch (const InputError& e) {
        if (o.strict) throw;
        latticeWhy = reason(e);
      }
    }
    if (!res.scrubbed && o.strict) skip(s, latticeWhy);
    if (!res.scrubbed && o.wall_tiles_across > 0) {
      const cv::Rect area = !extentFrame.empty() ? extentFrame : cv::Rect(0, 0, fsize.width, fsize.height);
      try {
        res.scrub = semantics::scrubTiles(f.image, semantics::wallTileGrid(area, fsize, o.wall_tiles_across), o.scrub_options, sc);
        res.scrubbed = res.scrub_wall_tiles = true;
        warn("scrub: " + latticeWhy + "; scrubbed on a plain-wall tiling of the " +
                               (extentFrame.empty() ? "image" : "extent"));
      } catch (const InputError& e) {
        latticeWhy += "; plain-wall tiling: " + reason(e);
      }
    }
    if (res.scrubbed) {
      s.ran = true;
      s.numbers["tiling"] = res.scrub_wall_tiles ? "plain wall" : "lattice";
      s.numbers["method"] = semantics::toString(o.scrub_options.method);
      s.numbers["bases"] = res.scrub.bases;
      s.numbers["tiles"] = res.scrub.grid.rects.size();
      s.numbers["full_tiles"] = res.scrub.full_tiles;
      s.numbers["fractional_tiles"] = res.scrub.fractional_tiles;
      s.numbers["replaced_tiles"] = res.scrub.replaced_tiles;
      s.numbers["outlier_fraction"] = res.scrub.outlier_fraction;
    } else {
      skip(s, latticeWhy);
    }
  }
  if (!res.scrubbed) {
    // Every output exists: the clean texture is the frame itself, nothing is an outlier.
    if (f.image.channels() == 1) cv::cvtColor(f.image, res.scrub.clean, cv::COLOR_GRAY2BGR);
    else res.scrub.clean = f.image.clone();
    res.scrub.outliers = cv::Mat::zeros(fsize, CV_8U);
    res.scrub.replaced = cv::Mat::zeros(fsize, CV_8U);
    res.scrub.tiled = cv::Mat::zeros(fsize, CV_8U);
  }
  ctx.setProgress(1.0, "done");
  return res;
}

}  // namespace fl::pipeline
