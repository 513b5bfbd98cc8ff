// facadelab-cli clean FRAMES --out DIR: thesis ch. 4 — the mosaic (registration, median, MAD,
// Ω), the building likelihood (motion + learned appearance) and two-stage timeline inpainting.
// Writes median.png, mad.png, mad.tiff, omega.png, stage1.png, clean.png, source_frame.png,
// source_frame.tiff, registration.json and report.json, with --likelihood-maps also
// likelihood.png (B = p_motion · p_app of the best view, Fig. 4.11 colours) and likelihood.tiff
// (B, p_app, p_motion as 3 float channels; 0.6-1 s at 18x360x240, so opt-in), all or nothing
// (staged directory).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/core/memory.h"
#include "engine/io/image_io.h"
#include "engine/pipeline/clean_job.h"

namespace fl::cli {


namespace {

struct CleanArgs {
  std::vector<std::string> frames;
  std::string out;
  std::string mask_edit;
  bool no_bundle_adjust = false;
  double memory_budget_gib = 0.0;
  pipeline::CleanJobOptions job = [] {
    pipeline::CleanJobOptions o;
    o.likelihood_maps = false;  // --likelihood-maps
    return o;
  }();
};

nlohmann::json numberOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

nlohmann::json registrationJson(const pipeline::CleanJobResult& r) {
  const auto& m = r.mosaic;
  nlohmann::json j;
  j["reference"] = m.reference;
  j["mosaic_size"] = {m.mosaic_size.width, m.mosaic_size.height};
  j["offset"] = {m.offset.x, m.offset.y};
  j["frames"] = nlohmann::json::array();
  for (std::size_t t = 0; t < m.frames.size(); ++t) {
    nlohmann::json H = nlohmann::json::array();
    for (double v : geometry::toArray(m.frames[t].to_mosaic)) H.push_back(v);
    j["frames"].push_back({{"file", m.frames[t].name},
                           {"index", t < m.kept.size() ? m.kept[t] : static_cast<int>(t)},
                           {"H", H},
                           {"inliers", m.frames[t].inliers},
                           {"rms_px", m.frames[t].rms_px}});
  }
  // rms_px: reprojection RMS (frame px) of the multi-frame feature tracks the bundle
  // adjustment uses, each track's point re-estimated for the chained (initial), refined and
  // adjusted homographies (§4.1.1); null when bundle adjustment is off. pair_rms_px: the
  // adjacent-pair inlier residual in mosaic px (what chaining minimises) at the same steps.
  j["rms_px"] = {{"initial", numberOrNull(m.track_rms_initial_px)},
                 {"refined", numberOrNull(m.track_rms_refined_px)},
                 {"bundle_adjusted", m.bundle_adjusted ? numberOrNull(m.track_rms_bundle_adjusted_px)
                                                       : nlohmann::json()}};
  j["dropped_frames"] = droppedFramesJson(m.dropped);
  j["pair_rms_px"] = {{"initial", m.rms_chained_px}, {"refined", m.rms_refined_px},
                      {"bundle_adjusted", m.rms_bundle_adjusted_px}};
  j["bundle_adjustment"] = {{"applied", m.bundle_adjusted}, {"tracks", m.ba_tracks},
                            {"rejected_tracks", m.ba_rejected_tracks},
                            {"observations", m.ba_observations}, {"iterations", m.ba_iterations},
                            {"ms", m.ba_seconds * 1000.0}};
  if (m.rectified) {
    nlohmann::json R = nlohmann::json::array();
    for (double v : geometry::toArray(m.rectification)) R.push_back(v);
    j["rectification"] = {{"H", R}, {"metric", m.rectification_metric}};
  }
  return j;
}

void runClean(const CleanArgs& args, const Globals& globals) {
  pipeline::CleanJobOptions opts = args.job;
  opts.mosaic.bundle_adjust = !args.no_bundle_adjust;
  opts.mosaic.memory_budget = memoryBudgetBytes(args.memory_budget_gib);
  opts.Check();  // bad option values are usage errors before any work
  const io::ImageSequence seq = loadFrameArguments(args.frames);
  if (!args.mask_edit.empty()) {
    cv::Mat m = io::loadImage(args.mask_edit);
    if (m.channels() == 3) cv::cvtColor(m, m, cv::COLOR_BGR2GRAY);
    opts.mask_edit = m;
  }

  pipeline::CleanJobResult r;
  {
    CliJob job(globals, "clean");
    r = pipeline::runCleanJob(seq.frames, seq.names, opts, job.context());
    job.finish();
  }

  StagedDirectory out(args.out);
  const auto& dir = out.tempPath();
  io::writeImage(dir / "median.png", r.mosaic.median);
  io::writeImage(dir / "mad.png", r.mosaic.mad_vis);
  io::writeImage(dir / "mad.tiff", r.mosaic.mad);
  io::writeImage(dir / "omega.png", r.omega);
  io::writeImage(dir / "stage1.png", r.stage1);
  io::writeImage(dir / "clean.png", r.clean);
  io::writeImage(dir / "source_frame.png",
                 pipeline::sourceFrameVisualization(r.source_frame, static_cast<int>(seq.frames.size())));
  cv::Mat raw;
  r.source_frame.convertTo(raw, CV_32F);
  io::writeImage(dir / "source_frame.tiff", raw);
  if (!r.likelihood.empty()) {
    io::writeImage(dir / "likelihood.png", inpaint::likelihoodVisualization(r.likelihood.building));
    cv::Mat planes[3] = {r.likelihood.building, r.likelihood.app, r.likelihood.motion}, bam;
    cv::merge(planes, 3, bam);
    io::writeImage(dir / "likelihood.tiff", bam);
  }
  atomicWriteFile(dir / "registration.json", registrationJson(r).dump(2) + "\n");

  nlohmann::json report;
  report["command"] = "clean";
  report["frames"] = seq.frames.size();
  report["registered_frames"] = r.mosaic.frames.size();
  report["dropped_frames"] = droppedFramesJson(r.mosaic.dropped);
  report["memory_budget_bytes"] = resolveMemoryBudget(opts.mosaic.memory_budget);
  report["peak_rss_bytes"] = peakResidentBytes();
  report["work_scale"] = r.work_scale;
  report["appearance"] = r.appearance;
  report["options"] = {{"patch", opts.patch},          {"stage2_patch", opts.stage2_patch},
                       {"tau_motion", opts.tau_motion}, {"T_motion", opts.T_motion},
                       {"tau_app", opts.tau_app},
                       {"bundle_adjust", opts.mosaic.bundle_adjust},
                       {"rectify", opts.mosaic.rectify},
                       {"seed", opts.seed},            {"stage2_search", opts.stage2_search},
                       {"likelihood_maps", opts.likelihood_maps},
                       {"mask_edit", args.mask_edit}};
  report["timings_ms"] = {{"mosaic", r.mosaic_ms},   {"motion", r.motion_ms},
                          {"learning", r.learning_ms}, {"stage1", r.stage1_ms},
                          {"stage2", r.stage2_ms},   {"stage2_search", r.stage2_search_ms},
                          {"stage2_search_cpu", r.stage2_search_cpu_ms},
                          {"likelihood_map", r.likelihood_map_ms}, {"compose", r.compose_ms},
                          {"total", r.total_ms}};
  if (!r.likelihood.empty())
    report["likelihood_map"] = {{"stride_px", r.likelihood.stride},
                                {"centres", r.likelihood.centres},
                                {"evaluations", r.likelihood.evaluations}};
  report["omega_pixels"] = r.omega_pixels;
  report["stage1_pixels"] = r.stage1_pixels;
  report["stage1_app_gated_pixels"] = r.stage1_app_gated;
  report["stage2_pixels"] = r.stage2_pixels;
  report["unfilled_pixels"] = r.unfilled_pixels;
  report["classifier"] = {{"name", r.appearance},
                          {"kfold_error", numberOrNull(r.classifier_error)},
                          {"folds", 5},
                          {"training_patches", r.training_patches},
                          {"positives", r.training_positives},
                          {"negatives", r.training_negatives},
                          {"negatives_junctions", r.training_junctions}};
  nlohmann::json all = nlohmann::json::array();
  for (const auto& e : r.classifier_errors)
    all.push_back({{"name", e.name}, {"kfold_error", e.error}, {"folds", e.folds}});
  report["classifier_errors"] = all;
  report["source_frame_codes"] = {{"frame", ">= 0"}, {"spatial", -1}, {"never_filled", -2},
                                  {"median_kept", -3}, {"not_imaged", -4}};
  atomicWriteFile(dir / "report.json", report.dump(2) + "\n");
  out.commit();

  report["out"] = std::filesystem::absolute(args.out).string();
  std::ostringstream text;
  char line[320];
  std::snprintf(line, sizeof line,
                "clean: %zu frames, mosaic %dx%d, |Ω| %d px: stage 1 filled %d from the timeline, "
                "stage 2 %d spatially, %d unfilled (%s, k-fold error %.3f)\n",
                r.mosaic.frames.size(), r.mosaic.mosaic_size.width, r.mosaic.mosaic_size.height,
                r.omega_pixels, r.stage1_pixels, r.stage2_pixels, r.unfilled_pixels,
                r.appearance.c_str(), r.classifier_error);
  text << line;
  for (const auto& d : r.mosaic.dropped) text << "dropped " << d.name << ": " << d.reason << "\n";
  std::snprintf(line, sizeof line,
                "timings: mosaic %.0f ms, motion %.0f ms, learning %.0f ms, stage 1 %.0f ms, "
                "stage 2 %.0f ms, total %.0f ms\n",
                r.mosaic_ms, r.motion_ms, r.learning_ms, r.stage1_ms, r.stage2_ms, r.total_ms);
  text << line << "wrote " << args.out
       << "/{median.png, mad.png, mad.tiff, omega.png, stage1.png, clean.png, source_frame.png, "
          "source_frame.tiff, "
       << (r.likelihood.empty() ? "" : "likelihood.png, likelihood.tiff, ") << "registration.json, report.json}";
  emitReport(globals, report, text.str());
}

}  // namespace

void registerCleanCommand(CLI::App& app, const Globals& globals) {
  auto args = std::make_shared<CleanArgs>();
  CLI::App* cmd = app.add_subcommand(
      "clean",
      "Clean facade texture map from a sequence (thesis ch. 4): mosaic + MAD polluted region, "
      "building likelihood (motion + appearance learned from automatically labelled patches), "
      "Stage 1 timeline inpainting and Stage 2 spatial inpainting.");
  addFramesAndOutOptions(cmd, args->frames, args->out);
  cmd->add_option("--appearance", args->job.appearance,
                  "Appearance likelihood: ssd (4.2), pca-knn, fb-knn, fb-svm (§4.2.3), pca-svm")
      ->check(CLI::IsMember({"ssd", "pca-knn", "fb-knn", "fb-svm", "pca-svm"}))
      ->capture_default_str();
  cmd->add_option("--patch", args->job.patch, "Stage 1 patch side (odd)")->capture_default_str();
  cmd->add_option("--stage2-patch", args->job.stage2_patch, "Stage 2 patch side (odd)")
      ->capture_default_str();
  cmd->add_option("--mask-edit", args->mask_edit,
                  "An edited Ω (mosaic-sized PNG, 255 = polluted) replacing the MAD mask");
  cmd->add_option("--seed", args->job.seed, "Seed (registration, labelling, cross-validation)")
      ->capture_default_str();
  cmd->add_option("--stage2-search", args->job.stage2_search,
                  "Stage 2 exemplar search: coarse-to-fine (fast), correlation (DFT) or exhaustive")
      ->check(CLI::IsMember({"coarse-to-fine", "correlation", "exhaustive"}))
      ->capture_default_str();
  cmd->add_option("--tau-app", args->job.tau_app,
                  "Stage 1 per-pixel colour gate (§4.3; 0 = off)")
      ->check(CLI::Range(0.0, 0.99))
      ->capture_default_str();
  cmd->add_option("--k1", args->job.mosaic.k1,
                  "Radial distortion k1 (Brown model about the image centre); frames are "
                  "undistorted before registration")
      ->check(CLI::Range(-1.0, 1.0));
  cmd->add_option("--k2", args->job.mosaic.k2, "Radial distortion k2")->check(CLI::Range(-1.0, 1.0));
  cmd->add_option("--focal-px", args->job.mosaic.focal_px,
                  "Focal length (px) of the distortion model (default: max(width, height))")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--rectify", args->job.mosaic.rectify,
                "Rectify the mosaic from the reference frame's vanishing points (§4.1.1)");
  addMemoryBudgetOption(cmd, args->memory_budget_gib);
  cmd->add_option("--work-max-pixels", args->job.work_max_pixels,
                  "Decide (registration, Ω, likelihoods, Stage 1/2) on frames scaled to at most this "
                  "many pixels and compose the result at full resolution (0: all at full resolution)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_flag("--no-bundle-adjust", args->no_bundle_adjust,
                "Skip the bundle adjustment over multi-frame tracks (§4.1.1)");
  cmd->add_option("--ba-loss", args->job.mosaic.ba_loss, "Bundle adjustment robust loss")
      ->check(CLI::IsMember({"huber", "cauchy", "none"}))
      ->capture_default_str();
  cmd->add_flag("--likelihood-maps", args->job.likelihood_maps,
                "Also write likelihood.png / likelihood.tiff: B = p_motion · p_app, p_app and p_motion "
                "of the view Stage 1 would pick (§4.2; costs about 0.6-1 s at 18x360x240)");
  cmd->add_flag("--compare-classifiers", args->job.compare_classifiers,
                "Also report the k-fold error of every feature/classifier pair");
  cmd->callback([args, &globals] { runClean(*args, globals); });
}

}  // namespace fl::cli
