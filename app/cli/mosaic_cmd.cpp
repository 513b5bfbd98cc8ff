// facadelab-cli mosaic FRAMES --out DIR: thesis §4.1 — register a sequence to its middle frame,
// warp, temporal median + MAD, polluted region Ω. Same job as the editor's Sequence workspace.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "app/cli/cli_common.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "engine/mosaic/feature_types.h"
#include "engine/pipeline/mosaic_job.h"

namespace fl::cli {

namespace {

struct MosaicArgs {
  std::vector<std::string> frames;
  std::string out;
  pipeline::MosaicJobOptions job;
  bool no_refine = false;
  bool no_bundle_adjust = false;
  double memory_budget_gib = 0.0;
};

nlohmann::json homographyJson(const geometry::Homography& H) {
  nlohmann::json a = nlohmann::json::array();
  for (double v : geometry::toArray(H)) a.push_back(v);
  return a;
}

nlohmann::json registrationJson(const pipeline::MosaicJobResult& r) {
  nlohmann::json j;
  j["reference"] = r.reference;
  j["offset"] = {r.offset.x, r.offset.y};
  j["mosaic_size"] = {r.mosaic_size.width, r.mosaic_size.height};
  j["rms_chained_px"] = r.rms_chained_px;
  j["rms_refined_px"] = r.rms_refined_px;
  j["rms_bundle_adjusted_px"] = r.rms_bundle_adjusted_px;
  // Bundle adjustment (§4.1.1): track reprojection RMS (frame px) before / after.
  const auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  j["bundle_adjustment"] = {{"applied", r.bundle_adjusted},
                            {"tracks", r.ba_tracks},
                            {"rejected_tracks", r.ba_rejected_tracks},
                            {"track_rms_px", {{"initial", num(r.track_rms_initial_px)},
                                              {"refined", num(r.track_rms_refined_px)},
                                              {"bundle_adjusted", num(r.track_rms_bundle_adjusted_px)}}}};
  if (r.rectified)
    j["rectification"] = {{"H", homographyJson(r.rectification)}, {"metric", r.rectification_metric}};
  j["mad_threshold"] = r.mad_threshold;
  j["polluted_fraction"] = r.polluted_fraction;
  j["dropped_frames"] = droppedFramesJson(r.dropped);
  j["frames"] = nlohmann::json::array();
  for (std::size_t t = 0; t < r.frames.size(); ++t) {
    const auto& f = r.frames[t];
    j["frames"].push_back({{"index", t < r.kept.size() ? r.kept[t] : static_cast<int>(t)},
                           {"name", f.name},
                           {"H", homographyJson(f.to_mosaic)},
                           {"matches", f.matches},
                           {"inliers", f.inliers},
                           {"rms_px", f.rms_px},
                           {"exposure", t < r.exposure.size()
                                            ? nlohmann::json{r.exposure[t][0], r.exposure[t][1],
                                                             r.exposure[t][2]}
                                            : nlohmann::json{1.0, 1.0, 1.0}}});
  }
  return j;
}

void runMosaic(const MosaicArgs& args, const Globals& globals) {
  pipeline::MosaicJobOptions opts = args.job;
  opts.refine = !args.no_refine;
  opts.bundle_adjust = !args.no_bundle_adjust;
  opts.keep_warped = false;
  opts.memory_budget = memoryBudgetBytes(args.memory_budget_gib);
  opts.Check();  // bad option values are usage errors (exit 2) before any work

  const io::ImageSequence seq = loadFrameArguments(args.frames);

  pipeline::MosaicJobResult result;
  {
    CliJob job(globals, "mosaic");
    result = pipeline::runMosaicJob(seq.frames, seq.names, opts, job.context());
    job.finish();
  }

  // Only now, with everything computed, the output directory is staged and committed.
  StagedDirectory out(args.out);
  const auto& dir = out.tempPath();
  io::writeImage(dir / "median.png", result.median);
  io::writeImage(dir / "mad.png", result.mad_vis);
  io::writeImage(dir / "mad.tiff", result.mad);
  io::writeImage(dir / "mask.png", result.mask);
  cv::Mat coverage = result.coverage;
  io::writeImage(dir / "coverage.png", coverage);
  nlohmann::json reg = registrationJson(result);
  reg["options"] = {{"features", opts.features},   {"estimator", opts.estimator},
                    {"seed", opts.seed},           {"refine", opts.refine},
                    {"threshold", opts.threshold}, {"ransac_reproj_px", opts.ransac_reproj_px},
                    {"max_features", opts.max_features}};
  atomicWriteFile(dir / "registration.json", reg.dump(2) + "\n");
  out.commit();

  nlohmann::json report = reg;
  report["command"] = "mosaic";
  report["out"] = std::filesystem::absolute(args.out).string();
  report["files"] = {"median.png", "mad.png", "mad.tiff", "mask.png", "coverage.png",
                     "registration.json"};
  std::ostringstream text;
  char line[256];
  std::snprintf(line, sizeof line,
                "mosaic: %zu frames, reference %d (%s), mosaic %dx%d, registration RMS %.2f px "
                "(chained %.2f px)\n",
                result.frames.size(), result.reference,
                result.frames[static_cast<std::size_t>(result.reference)].name.c_str(),
                result.mosaic_size.width, result.mosaic_size.height, result.rms_refined_px,
                result.rms_chained_px);
  text << line;
  std::snprintf(line, sizeof line, "polluted region: %.1f%% of imaged pixels (MAD > %.2f)\n",
                100.0 * result.polluted_fraction, result.mad_threshold);
  for (const auto& d : result.dropped) text << "dropped " << d.name << ": " << d.reason << "\n";
  text << line << "wrote " << args.out << "/{median.png, mad.png, mad.tiff, mask.png, coverage.png, registration.json}";
  emitReport(globals, report, text.str());
}

}  // namespace

void registerMosaicCommand(CLI::App& app, const Globals& globals) {
  auto args = std::make_shared<MosaicArgs>();
  CLI::App* cmd = app.add_subcommand(
      "mosaic",
      "Register a facade sequence to its middle frame (features + RANSAC homographies), warp "
      "it into a mosaic and compute the temporal median, the MAD (summed over channels) and the "
      "polluted region (thesis §4.1). Writes median.png, mad.png (8-bit view), mad.tiff (float), "
      "mask.png (255 = polluted), coverage.png (frames per pixel) and registration.json.");
  addFramesAndOutOptions(cmd, args->frames, args->out);
  cmd->add_option("--features", args->job.features, "Feature detector: orb (fast) or akaze")
      ->check(CLI::IsMember(fl::mosaic::featureTypeNames()))
      ->capture_default_str();
  cmd->add_option("--max-features", args->job.max_features, "Keypoints per frame")
      ->check(CLI::Range(50, 100000))
      ->capture_default_str();
  cmd->add_option("--estimator", args->job.estimator,
                  "Robust homography estimator: ransac (§4.1.1) or magsac (USAC MAGSAC++)")
      ->check(CLI::IsMember({"ransac", "magsac"}))
      ->capture_default_str();
  cmd->add_option("--ransac-px", args->job.ransac_reproj_px, "RANSAC inlier threshold (px)")
      ->check(CLI::Range(0.1, 50.0))
      ->capture_default_str();
  cmd->add_option("--reference", args->job.reference,
                  "Reference frame (0-based); default ceil(N/2)-1, the middle frame (§4.1.1)")
      ->check(CLI::Range(0, 1'000'000));
  cmd->add_option("--seed", args->job.seed, "RANSAC seed (same seed, same result)")
      ->capture_default_str();
  cmd->add_option("--threshold", args->job.threshold,
                  "MAD threshold for the polluted region: mean (§4.1.2) or x84 (X-84 rule)")
      ->check(CLI::IsMember({"mean", "x84"}))
      ->capture_default_str();
  cmd->add_flag("--no-refine", args->no_refine,
                "Skip the refinement pass on warped neighbours (§4.1.1)");
  cmd->add_option("--k1", args->job.k1,
                  "Radial distortion k1 (Brown model about the image centre); frames are "
                  "undistorted before registration")
      ->check(CLI::Range(-1.0, 1.0));
  cmd->add_option("--k2", args->job.k2, "Radial distortion k2")->check(CLI::Range(-1.0, 1.0));
  cmd->add_option("--focal-px", args->job.focal_px,
                  "Focal length (px) of the distortion model (default: max(width, height))")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--rectify", args->job.rectify,
                "Rectify the mosaic from the reference frame's vanishing points (§4.1.1)");
  addMemoryBudgetOption(cmd, args->memory_budget_gib);
  cmd->add_flag("--no-bundle-adjust", args->no_bundle_adjust,
                "Skip the bundle adjustment over multi-frame tracks (§4.1.1)");
  cmd->add_option("--ba-loss", args->job.ba_loss, "Bundle adjustment robust loss")
      ->check(CLI::IsMember({"huber", "cauchy", "none"}))
      ->capture_default_str();
  cmd->callback([args, &globals] { runMosaic(*args, globals); });
}

}  // namespace fl::cli
