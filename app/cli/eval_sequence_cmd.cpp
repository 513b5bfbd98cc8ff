// facadelab-cli eval sequence --dataset DIR...: the clean job (thesis ch. 4) on real walks past
// a facade (Herz-Jesu P8/P25 of the Strecha set, the Sceaux castle walk, or any folder with an
// images/ subfolder), one walk at a time, reporting what a user waits for and pays: wall time,
// peak resident memory (VmHWM, reset per walk), the share of the imaged mosaic flagged as
// polluted (Ω), the frames dropped with their reasons, and what Stage 1 / Stage 2 filled.
// --scale resizes the frames first (the frame-size benchmark: phone-sized frames from the
// walks). The data stays where it is; with --out, each walk's clean.png, median.png,
// omega.png and source_frame.png and a report.json are written there (all or nothing).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/core/image_metrics.h"
#include "engine/core/memory.h"
#include "engine/io/image_io.h"
#include "engine/pipeline/clean_job.h"
#include "engine/pipeline/full_resolution.h"
#include "engine/synth/photo_sequence.h"

namespace fl::cli {

namespace fs = std::filesystem;

namespace {

struct SequenceEvalArgs {
  std::vector<std::string> datasets;
  std::string out;
  double scale = 1.0;
  int limit = 0;
  std::string exposure = "median";
  double memory_budget_gib = 0.0;
  std::int64_t work_max_pixels = pipeline::CleanJobOptions{}.work_max_pixels;
  std::uint64_t seed = 0;
  bool plane_align = pipeline::MosaicJobOptions{}.plane_align;
  std::string threshold = "mean";
  bool mosaic_only = false;
  int mad_tolerance_px = pipeline::MosaicJobOptions{}.mad_tolerance_px;
  bool direct = pipeline::MosaicJobOptions{}.direct_to_reference;
  bool mask_ground = pipeline::MosaicJobOptions{}.mask_ground;
  double max_unanchored_perspective = pipeline::MosaicJobOptions{}.max_unanchored_perspective;
  bool wide_baseline = pipeline::MosaicJobOptions{}.wide_baseline_fallback;
  bool anchor_neighbours = pipeline::MosaicJobOptions{}.anchor_to_neighbours;
  int reconnect = pipeline::MosaicJobOptions{}.reconnect_attempts;
  double omega_noise_k = pipeline::MosaicJobOptions{}.omega_noise_k;
  double omega_shift_px = pipeline::MosaicJobOptions{}.omega_shift_px;
  bool parallax = pipeline::MosaicJobOptions{}.parallax_omega;
  bool ground_is_structure = pipeline::MosaicJobOptions{}.parallax.ground_is_structure;
  bool add_front = pipeline::MosaicJobOptions{}.parallax.add_front;
};

// What the parallax revision of Ω did (shares of the imaged mosaic).
void parallaxJson(nlohmann::json& j, const pipeline::MosaicJobResult& m) {
  j["parallax_applied"] = m.parallax_applied;
  j["mad_omega_share"] = m.mad_polluted_fraction;
  j["parallax_removed_behind"] = m.parallax_removed_behind;
  j["parallax_removed_ground"] = m.parallax_removed_ground;
  j["parallax_added_front"] = m.parallax_added_front;
  j["parallax_kept_front"] = m.parallax_kept_front;
  j["parallax_seconds"] = m.parallax_seconds;
}

struct Walk {
  std::string name;
  fs::path images;
};

// A folder with images/ is one walk; otherwise each subfolder with images/ is (sorted).
std::vector<Walk> findWalks(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw InputError(dir.string(), "is not a folder");
  if (fs::is_directory(dir / "images")) return {{dir.filename().string(), dir / "images"}};
  std::vector<Walk> walks;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && fs::is_directory(e.path() / "images"))
      walks.push_back({e.path().filename().string(), e.path() / "images"});
  std::sort(walks.begin(), walks.end(), [](const Walk& a, const Walk& b) { return a.name < b.name; });
  if (walks.empty()) throw InputError(dir.string(), "holds no walk (a folder with an images/ subfolder)");
  return walks;
}

nlohmann::json runWalk(const Walk& w, const SequenceEvalArgs& a, const Globals& globals,
                       const fs::path* outDir, std::string& text) {
  nlohmann::json j{{"walk", w.name}, {"images", w.images.string()}};
  const bool reset = resetPeakResident();
  const auto t0 = std::chrono::steady_clock::now();
  try {
    io::ImageSequence seq = loadFrameArguments({w.images.string()});
    if (a.limit > 0 && static_cast<int>(seq.frames.size()) > a.limit) {
      seq.frames.resize(static_cast<std::size_t>(a.limit));
      seq.names.resize(static_cast<std::size_t>(a.limit));
    }
    j["frame_size_input"] = {seq.size().width, seq.size().height};
    if (a.scale != 1.0)
      for (auto& f : seq.frames) {
        cv::Mat big;
        cv::resize(f, big, {}, a.scale, a.scale, a.scale > 1.0 ? cv::INTER_CUBIC : cv::INTER_AREA);
        f = big;
      }
    j["frames"] = seq.frames.size();
    j["frame_size"] = {seq.size().width, seq.size().height};
    pipeline::CleanJobOptions o;
    o.mosaic.plane_align = a.plane_align;
    o.mosaic.threshold = a.threshold;
    o.mosaic.mad_tolerance_px = a.mad_tolerance_px;
    o.mosaic.direct_to_reference = a.direct;
    o.mosaic.mask_ground = a.mask_ground;
    o.mosaic.max_unanchored_perspective = a.max_unanchored_perspective;
    o.mosaic.wide_baseline_fallback = a.wide_baseline;
    o.mosaic.anchor_to_neighbours = a.anchor_neighbours;
    o.mosaic.reconnect_attempts = a.reconnect;
    o.mosaic.omega_noise_k = a.omega_noise_k;
    o.mosaic.omega_shift_px = a.omega_shift_px;
    o.mosaic.parallax_omega = a.parallax;
    o.mosaic.parallax.ground_is_structure = a.ground_is_structure;
    o.mosaic.parallax.add_front = a.add_front;
    o.likelihood_maps = false;
    o.seed = a.seed;
    o.mosaic.memory_budget = memoryBudgetBytes(a.memory_budget_gib);
    o.mosaic.exposure_compensation = a.exposure != "off";
    o.mosaic.exposure_to_median = a.exposure == "median";
    o.work_max_pixels = a.work_max_pixels;
    if (a.mosaic_only) {
      // Registration, median, MAD and Ω only, at the clean job's working resolution: the
      // quick measurement of what registration changes in Ω.
      const double ws = pipeline::workingScale(seq.size(), a.work_max_pixels);
      if (ws < 1.0)
        for (auto& f : seq.frames) {
          cv::Mat small;
          cv::resize(f, small, {}, ws, ws, cv::INTER_AREA);
          f = small;
        }
      o.mosaic.max_mosaic_pixels = std::max(1, static_cast<int>(o.mosaic.max_mosaic_pixels * std::min(1.0, ws * ws)));
      pipeline::MosaicJobResult m;
      {
        CliJob job(globals, "eval sequence " + w.name);
        m = pipeline::runMosaicJob(seq.frames, seq.names, o.mosaic, job.context());
        job.finish();
      }
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      j["ok"] = true;
      j["mosaic_only"] = true;
      j["work_scale"] = std::min(1.0, ws);
      j["registered_frames"] = m.frames.size();
      j["dropped_frames"] = droppedFramesJson(m.dropped);
      j["mosaic_size"] = {m.mosaic_size.width, m.mosaic_size.height};
      j["seconds"] = seconds;
      j["peak_rss_bytes"] = peakResidentBytes();
      j["omega_share"] = m.polluted_fraction;
      j["mad_threshold"] = m.mad_threshold;
      j["plane_aligned_frames"] = m.plane_aligned_frames;
      j["plane_region_fraction"] = m.plane_region_fraction;
      j["plane_align_seconds"] = m.plane_align_seconds;
      j["plane_shift_px"] = m.plane_shift_px;
      j["plane_inlier_share"] = m.plane_inlier_share;
      j["registration_rms_px"] = m.rms_bundle_adjusted_px;
      j["direct_registered"] = m.direct_registered;
      j["direct_wide"] = m.direct_wide;
      j["pairs_wide"] = m.pairs_wide;
      j["direct_via_neighbour"] = m.direct_via_neighbour;
      j["ground_row"] = m.ground_row;
      j["omega_noise"] = m.omega_noise;
      parallaxJson(j, m);
      if (outDir) {
        const fs::path d = *outDir / w.name;
        fs::create_directories(d);
        io::writeImage(d / "median.png", m.median);
        io::writeImage(d / "omega.png", m.mask);
        io::writeImage(d / "mad.png", m.mad_vis);
      }
      char line[300];
      std::snprintf(line, sizeof line,
                    "%s: %zu/%zu frames registered (mosaic only), %.1f s, Ω %.1f%% (MAD threshold %.1f), "
                    "plane alignment moved %d frames\n",
                    w.name.c_str(), m.frames.size(), seq.frames.size(), seconds, 100.0 * m.polluted_fraction,
                    m.mad_threshold, m.plane_aligned_frames);
      text += line;
      for (const auto& d : m.dropped) text += "  dropped " + d.name + ": " + d.reason + "\n";
      return j;
    }
    pipeline::CleanJobResult r;
    {
      CliJob job(globals, "eval sequence " + w.name);
      r = pipeline::runCleanJob(seq.frames, seq.names, o, job.context());
      job.finish();
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const int imaged = cv::countNonZero(r.mosaic.coverage > 0);
    const double omegaShare = imaged > 0 ? double(r.omega_pixels) / imaged : 0.0;
    j["ok"] = true;
    j["registered_frames"] = r.mosaic.frames.size();
    j["dropped_frames"] = droppedFramesJson(r.mosaic.dropped);
    j["mosaic_size"] = {r.mosaic.mosaic_size.width, r.mosaic.mosaic_size.height};
    j["seconds"] = seconds;
    j["peak_rss_bytes"] = peakResidentBytes();
    j["peak_rss_per_walk"] = reset;  // false: the process's peak so far, not this walk's alone
    j["imaged_pixels"] = imaged;
    j["omega_pixels"] = r.omega_pixels;
    j["omega_share"] = omegaShare;
    j["stage1_pixels"] = r.stage1_pixels;
    j["stage2_pixels"] = r.stage2_pixels;
    j["unfilled_pixels"] = r.unfilled_pixels;
    j["exposure"] = a.exposure;
    j["work_scale"] = r.work_scale;
    j["registration_rms_px"] = r.mosaic.rms_bundle_adjusted_px;
    j["direct_registered"] = r.mosaic.direct_registered;
    j["direct_wide"] = r.mosaic.direct_wide;
    j["pairs_wide"] = r.mosaic.pairs_wide;
    j["direct_via_neighbour"] = r.mosaic.direct_via_neighbour;
    j["ground_row"] = r.mosaic.ground_row;
    j["omega_noise"] = r.mosaic.omega_noise;
    j["mad_threshold"] = r.mosaic.mad_threshold;
    parallaxJson(j, r.mosaic);
    j["plane_aligned_frames"] = r.mosaic.plane_aligned_frames;
    j["plane_region_fraction"] = r.mosaic.plane_region_fraction;
    j["timings_ms"] = {{"mosaic", r.mosaic_ms}, {"motion", r.motion_ms}, {"learning", r.learning_ms},
                       {"stage1", r.stage1_ms}, {"stage2", r.stage2_ms}, {"compose", r.compose_ms},
                       {"total", r.total_ms}};
    if (outDir) {
      const fs::path d = *outDir / w.name;
      fs::create_directories(d);
      io::writeImage(d / "clean.png", r.clean);
      io::writeImage(d / "median.png", r.mosaic.median);
      io::writeImage(d / "omega.png", r.omega);
      io::writeImage(d / "source_frame.png",
                     pipeline::sourceFrameVisualization(r.source_frame, static_cast<int>(seq.frames.size())));
    }
    char line[400];
    std::snprintf(line, sizeof line,
                  "%s: %zu/%zu frames %dx%d registered, mosaic %dx%d, %.1f s, peak RSS %s, Ω %.1f%% "
                  "of the imaged mosaic (stage 1 %d px, stage 2 %d px, %d unfilled)\n",
                  w.name.c_str(), r.mosaic.frames.size(), seq.frames.size(), seq.size().width,
                  seq.size().height, r.mosaic.mosaic_size.width, r.mosaic.mosaic_size.height, seconds,
                  formatBytes(double(peakResidentBytes())).c_str(), 100.0 * omegaShare, r.stage1_pixels,
                  r.stage2_pixels, r.unfilled_pixels);
    text += line;
    for (const auto& d : r.mosaic.dropped) text += "  dropped " + d.name + ": " + d.reason + "\n";
  } catch (const Cancelled&) {
    throw;
  } catch (const Error& e) {
    // One walk that cannot be cleaned is a result of the evaluation, not the end of it.
    j["ok"] = false;
    j["error"] = e.what();
    j["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    j["peak_rss_bytes"] = peakResidentBytes();
    text += w.name + ": failed: " + e.what() + "\n";
  }
  return j;
}

void runEvalSequence(const SequenceEvalArgs& a, const Globals& globals) {
  std::vector<Walk> walks;
  for (const auto& d : a.datasets)
    for (auto& w : findWalks(d)) walks.push_back(std::move(w));
  std::unique_ptr<StagedDirectory> out;
  if (!a.out.empty()) out = std::make_unique<StagedDirectory>(a.out);
  nlohmann::json report{{"command", "eval sequence"},
                        {"scale", a.scale},
                        {"exposure", a.exposure},
                        {"plane_align", a.plane_align},
                        {"threshold", a.threshold},
                        {"mad_tolerance_px", a.mad_tolerance_px},
                        {"direct_to_reference", a.direct},
                        {"mask_ground", a.mask_ground},
                        {"wide_baseline", a.wide_baseline},
                        {"anchor_neighbours", a.anchor_neighbours},
                        {"reconnect_attempts", a.reconnect},
                        {"omega_noise_k", a.omega_noise_k},
                        {"omega_shift_px", a.omega_shift_px},
                        {"parallax", a.parallax},
                        {"ground_is_structure", a.ground_is_structure},
                        {"add_front", a.add_front},
                        {"memory_budget_bytes", resolveMemoryBudget(memoryBudgetBytes(a.memory_budget_gib))},
                        {"walks", nlohmann::json::array()}};
  std::string text;
  for (const auto& w : walks) {
    const fs::path dir = out ? out->tempPath() : fs::path();
    report["walks"].push_back(runWalk(w, a, globals, out ? &dir : nullptr, text));
  }
  if (out) {
    atomicWriteFile(out->tempPath() / "report.json", report.dump(2) + "\n");
    out->commit();
    text += "wrote " + a.out + "/{report.json, WALK/{clean, median, omega, source_frame}.png}";
  }
  emitReport(globals, report, text);
}

// eval photo-occluders: synthetic walks on real facade photos (engine/synth/photo_sequence.h),
// cleaned by the same job, scored against the photo: PSNR of clean.png and of the median over
// the majority-occluded pixels (hidden in at least half of their frames) and the minority-
// occluded ones, per sequence.
struct PhotoEvalArgs {
  std::string dataset;
  std::string out;
  int count = 6;
  int first = 0;
  int frames = 15;
  int width = 480;
  int height = 360;
  int occluders = 6;
  bool dense_trees = false;
  std::uint64_t seed = 1;
  bool parallax = pipeline::MosaicJobOptions{}.parallax_omega;
};

void runPhotoEval(const PhotoEvalArgs& a, const Globals& globals) {
  fs::path base = fs::path(a.dataset) / "base";
  if (!fs::is_directory(base)) base = a.dataset;
  if (!fs::is_directory(base)) throw InputError(a.dataset, "is not a folder");
  std::vector<fs::path> photos;
  for (const auto& e : fs::directory_iterator(base))
    if (e.is_regular_file() && e.path().extension() == ".jpg") photos.push_back(e.path());
  std::sort(photos.begin(), photos.end());
  if (photos.empty()) throw InputError(base.string(), "holds no .jpg facade photo");
  // Spread over the set (every step-th from `first`), the same photos for the same arguments.
  const int step = std::max(1, static_cast<int>(photos.size()) / std::max(1, a.count));
  std::unique_ptr<StagedDirectory> out;
  if (!a.out.empty()) out = std::make_unique<StagedDirectory>(a.out);
  nlohmann::json report{{"command", "eval photo-occluders"}, {"dataset", a.dataset}, {"frames", a.frames},
                        {"frame_size", {a.width, a.height}}, {"occluders", a.occluders},
                        {"dense_trees", a.dense_trees}, {"seed", a.seed}, {"parallax", a.parallax},
                        {"sequences", nlohmann::json::array()}};
  std::string text;
  double sumGain = 0.0, worstGain = 1e300;
  int n = 0;
  for (int i = 0; i < a.count; ++i) {
    const std::size_t idx = static_cast<std::size_t>(a.first + i * step);
    if (idx >= photos.size()) break;
    const fs::path& photoPath = photos[idx];
    const cv::Mat photo = io::loadImage(photoPath);
    synth::PhotoSequenceOptions po;
    po.sequence.frames = a.frames;
    po.sequence.width = a.width;
    po.sequence.height = a.height;
    po.sequence.occluders = a.occluders;
    po.sequence.seed = a.seed + idx;
    po.dense_trees = a.dense_trees;
    const synth::SyntheticSequence seq = synth::generatePhotoSequence(photo, po);
    std::vector<cv::Mat> images;
    std::vector<std::string> names;
    for (const auto& f : seq.frames) {
      images.push_back(f.image);
      names.push_back(f.name);
    }
    pipeline::CleanJobOptions o;
    o.seed = a.seed;
    o.likelihood_maps = false;
    o.mosaic.parallax_omega = a.parallax;
    const auto t0 = std::chrono::steady_clock::now();
    nlohmann::json j{{"photo", photoPath.filename().string()},
                     {"occlusion", {{"clean", seq.stats.clean}, {"minority", seq.stats.minority},
                                    {"majority", seq.stats.majority}, {"unanimous", seq.stats.unanimous}}}};
    try {
      pipeline::CleanJobResult r;
      {
        CliJob job(globals, "eval photo-occluders " + photoPath.filename().string());
        r = pipeline::runCleanJob(images, names, o, job.context());
        job.finish();
      }
      // Result mosaic -> the truth's mosaic coordinates (the registration's offset may differ).
      const cv::Point2d shift = seq.offset - r.mosaic.offset;
      const cv::Matx23d T(1, 0, shift.x, 0, 1, shift.y);
      const auto toTruth = [&](const cv::Mat& m) {
        cv::Mat t;
        cv::warpAffine(m, t, T, seq.mosaic_size, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
        return t;
      };
      const cv::Mat clean = toTruth(r.clean), median = toTruth(r.mosaic.median);
      const cv::Mat resultCov = toTruth(r.mosaic.coverage > 0);
      cv::Mat hidden;
      cv::subtract(seq.coverage, seq.occlusion_count, hidden);
      cv::Mat hidden2;
      hidden.convertTo(hidden2, CV_16U, 2.0);
      cv::Mat cov16;
      seq.coverage.convertTo(cov16, CV_16U);
      const cv::Mat imaged = (seq.coverage > 0) & (resultCov > 0);
      const cv::Mat majority = (hidden2 >= cov16) & imaged;
      const cv::Mat minority = (hidden > 0) & (hidden2 < cov16) & imaged;
      const double pMajC = maskedPsnr(clean, seq.facade, majority), pMajM = maskedPsnr(median, seq.facade, majority);
      const double pMinC = maskedPsnr(clean, seq.facade, minority), pMinM = maskedPsnr(median, seq.facade, minority);
      const double pAllC = maskedPsnr(clean, seq.facade, imaged), pAllM = maskedPsnr(median, seq.facade, imaged);
      j["ok"] = true;
      j["registered_frames"] = r.mosaic.frames.size();
      j["omega_share"] = double(r.omega_pixels) / std::max(1, cv::countNonZero(r.mosaic.coverage > 0));
      j["majority_pixels"] = cv::countNonZero(majority);
      j["minority_pixels"] = cv::countNonZero(minority);
      j["psnr_majority_clean_db"] = pMajC;
      j["psnr_majority_median_db"] = pMajM;
      j["psnr_minority_clean_db"] = pMinC;
      j["psnr_minority_median_db"] = pMinM;
      j["psnr_all_clean_db"] = pAllC;
      j["psnr_all_median_db"] = pAllM;
      j["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double gain = pMajC - pMajM;
      sumGain += gain;
      worstGain = std::min(worstGain, gain);
      ++n;
      char line[300];
      std::snprintf(line, sizeof line,
                    "%s: majority-occluded %.2f dB (median %.2f, %+.2f), minority %.2f dB (median %.2f, %+.2f), "
                    "Ω %.1f %%\n",
                    photoPath.filename().string().c_str(), pMajC, pMajM, gain, pMinC, pMinM, pMinC - pMinM,
                    100.0 * j["omega_share"].get<double>());
      text += line;
      if (out) {
        const fs::path d = out->tempPath() / photoPath.stem();
        fs::create_directories(d);
        io::writeImage(d / "clean.png", clean);
        io::writeImage(d / "median.png", median);
        io::writeImage(d / "truth.png", seq.facade);
        io::writeImage(d / "omega.png", toTruth(r.omega));
        io::writeImage(d / "frame_ref.png", seq.frames[static_cast<std::size_t>(seq.reference)].image);
      }
    } catch (const Cancelled&) {
      throw;
    } catch (const Error& e) {
      j["ok"] = false;
      j["error"] = e.what();
      text += photoPath.filename().string() + ": failed: " + e.what() + "\n";
    }
    report["sequences"].push_back(j);
  }
  report["mean_majority_gain_db"] = n ? sumGain / n : 0.0;
  report["worst_majority_gain_db"] = n ? worstGain : 0.0;
  char line[200];
  std::snprintf(line, sizeof line, "mean majority-occluded gain over the median %+.2f dB, worst %+.2f dB (%d sequences)",
                n ? sumGain / n : 0.0, n ? worstGain : 0.0, n);
  text += line;
  if (out) {
    atomicWriteFile(out->tempPath() / "report.json", report.dump(2) + "\n");
    out->commit();
  }
  emitReport(globals, report, text);
}

void registerPhotoEval(CLI::App* eval, const Globals& globals) {
  auto a = std::make_shared<PhotoEvalArgs>();
  auto* e = eval->add_subcommand(
      "photo-occluders",
      "Synthetic walks on real facade photos (occluders at their true depths), cleaned and scored "
      "against the photo: PSNR over majority- and minority-occluded pixels, clean vs the median");
  e->add_option("--dataset", a->dataset, "Facade photos: cmp_facade_base (its base/*.jpg) or a folder of .jpg")
      ->required();
  e->add_option("--out", a->out, "Write each sequence's clean/median/truth/omega PNGs and report.json here");
  e->add_option("--count", a->count, "Sequences (photos spread over the set)")->check(CLI::Range(1, 400))->capture_default_str();
  e->add_option("--first", a->first, "Index of the first photo (sorted by name)")->check(CLI::NonNegativeNumber)->capture_default_str();
  e->add_option("--frames", a->frames, "Frames per sequence")->check(CLI::Range(3, 255))->capture_default_str();
  e->add_option("--width", a->width, "Frame width")->check(CLI::Range(160, 1920))->capture_default_str();
  e->add_option("--height", a->height, "Frame height")->check(CLI::Range(100, 1440))->capture_default_str();
  e->add_option("--occluders", a->occluders, "Occluders per sequence")->check(CLI::Range(0, 32))->capture_default_str();
  e->add_flag("--dense-trees", a->dense_trees,
              "Every occluder a tree at 5-12 m, every other one bare trunk and branches");
  e->add_option("--seed", a->seed, "Seed (each photo's sequence adds its index)")->capture_default_str();
  e->add_option("--parallax", a->parallax, "Revise Ω by parallax (as eval sequence --parallax)")->capture_default_str();
  e->callback([a, &globals] { runPhotoEval(*a, globals); });
}

}  // namespace

void registerSequenceEval(CLI::App& app, const Globals& globals) {
  CLI::App* eval = evalCommand(app);
  auto a = std::make_shared<SequenceEvalArgs>();
  auto* e = eval->add_subcommand(
      "sequence",
      "The clean job (thesis ch. 4) on real walks past a facade: time, peak memory, Ω share, "
      "dropped frames and what was filled, per walk (a folder with images/, or a folder of them)");
  e->add_option("--dataset", a->datasets, "Walk folder(s), e.g. strecha_mvs_facades or sceaux_castle")
      ->required();
  e->add_option("--out", a->out, "Write each walk's clean/median/omega/source_frame PNGs and report.json here");
  e->add_option("--scale", a->scale, "Resize every frame by this factor first (frame-size benchmark)")
      ->check(CLI::Range(0.1, 4.0))
      ->capture_default_str();
  e->add_option("--limit", a->limit, "Only the first N frames of each walk (0 = all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  e->add_option("--exposure", a->exposure,
                "Exposure compensation before the median: median (gains against the consensus), "
                "chain (neighbour to neighbour) or off")
      ->check(CLI::IsMember({"median", "chain", "off"}))
      ->capture_default_str();
  e->add_option("--seed", a->seed, "Seed (registration, labelling)")->capture_default_str();
  e->add_option("--work-max-pixels", a->work_max_pixels,
                "Working resolution: frames above this many pixels are decided scaled down and "
                "composed at full resolution (0: all at full resolution)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  e->add_option("--plane-align", a->plane_align,
                "Dense alignment of the frames on the dominant (facade) plane before the median")
      ->capture_default_str();
  e->add_option("--threshold", a->threshold, "MAD threshold of Ω: mean (§4.1.2) or x84")
      ->check(CLI::IsMember({"mean", "x84"}))
      ->capture_default_str();
  e->add_option("--mad-tolerance", a->mad_tolerance_px,
                "MAD tolerant to this much misregistration / parallax (px; 0: the MAD of §4.1.2)")
      ->check(CLI::Range(0, 10))
      ->capture_default_str();
  e->add_option("--direct", a->direct,
                "Register every frame directly to the reference frame's plane where they overlap")
      ->capture_default_str();
  e->add_option("--mask-ground", a->mask_ground,
                "Mask the ground below the facade's base in the reference frame before the direct RANSAC")
      ->capture_default_str();
  e->add_option("--max-unanchored-perspective", a->max_unanchored_perspective,
                "Drop end frames the reference frame cannot anchor that are this oblique (0: keep)")
      ->capture_default_str();
  e->add_option("--wide-baseline", a->wide_baseline,
                "Retry pairs and direct matches ORB cannot register with AKAZE (and, direct, by tracking)")
      ->capture_default_str();
  e->add_option("--anchor-neighbours", a->anchor_neighbours,
                "Match frames the reference frame cannot anchor against their anchored neighbour instead")
      ->capture_default_str();
  e->add_option("--reconnect", a->reconnect,
                "Try a frame that does not register to its neighbour against this many other kept frames "
                "(a walk that comes back; 0: none)")
      ->check(CLI::Range(0, 100))
      ->capture_default_str();
  e->add_option("--omega-noise", a->omega_noise_k,
                "Absolute part of the Ω threshold: K x the MAD of flat timelines (+ --omega-shift x the "
                "median's gradient), combined with the mean rule by max (0: the mean rule alone)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  e->add_option("--omega-shift", a->omega_shift_px, "Misregistration (px) the absolute Ω threshold tolerates at edges")
      ->check(CLI::Range(0.0, 20.0))
      ->capture_default_str();
  e->add_option("--parallax", a->parallax,
                "Revise Ω by parallax: static structure behind the facade plane (or the ground) is not "
                "pollution, static structure in front of it is")
      ->capture_default_str();
  e->add_option("--parallax-ground", a->ground_is_structure,
                "With --parallax: the ground below the facade, at the ground's parallax, is not Ω")
      ->capture_default_str();
  e->add_option("--parallax-add-front", a->add_front,
                "With --parallax: static textured structure in front of the facade is Ω even where the MAD missed it")
      ->capture_default_str();
  e->add_flag("--mosaic-only", a->mosaic_only,
              "Stop after the mosaic (registration, median, MAD, Ω) at the working resolution");
  addMemoryBudgetOption(e, a->memory_budget_gib);
  e->callback([a, &globals] { runEvalSequence(*a, globals); });
  registerPhotoEval(eval, globals);
}

}  // namespace fl::cli
