// facadelab-cli synth {sequence,facade,aerial,nrt}: synthetic scenes with ground truth (the
// honest test inputs of every later algorithm). Each writes its --out DIR atomically through a
// StagedDirectory: on error or Ctrl-C nothing is left behind.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "app/cli/cli_common.h"
#include "app/cli/gps_noise_args.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/synth/aerial.h"
#include "engine/synth/facade_scene.h"
#include "engine/synth/nrt.h"
#include "engine/synth/sequence.h"

namespace fl::cli {

namespace {

std::string percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f%%", 100.0 * v);
  return buf;
}

void addCommon(CLI::App* cmd, std::string& out, std::uint64_t& seed) {
  cmd->add_option("--out", out, "Output directory (created if missing, written atomically)")
      ->required();
  cmd->add_option("--seed", seed, "Random seed: the same seed gives byte-identical output")
      ->capture_default_str();
}

void addImageSize(CLI::App* cmd, int& width, int& height, const char* what = "Image") {
  cmd->add_option("--width", width, std::string(what) + " width")->capture_default_str();
  cmd->add_option("--height", height, std::string(what) + " height")->capture_default_str();
}

// What every synth command does around its generator: check the options, generate under a
// progress line, write into --out through a StagedDirectory (on error or Ctrl-C nothing is left
// behind). `write(scene, dir)` writes the scene's files.
template <class Options, class Generate, class Write>
auto generateInto(const std::string& command, const std::string& out, const Options& options,
                  const Globals& globals, Generate generate, Write write) {
  options.Check();
  CliJob job(globals, command);
  auto scene = generate(options, job.context());
  StagedDirectory staged(out);
  write(scene, staged.tempPath());
  staged.commit();
  job.finish();
  return scene;
}

// The fields every synth report starts with (and the size of the one image, when there is one).
nlohmann::json reportHead(const std::string& command, const std::string& out, std::uint64_t seed,
                          const cv::Mat& image = cv::Mat()) {
  nlohmann::json report;
  report["command"] = command;
  report["out"] = std::filesystem::absolute(out).string();
  report["seed"] = seed;
  if (!image.empty()) report["image_size"] = {image.cols, image.rows};
  return report;
}

// The arguments of `synth sequence`, `facade` and `nrt`: the output folder and the generator's options.
template <class Options>
struct SynthArgs {
  std::string out;
  Options options;
};

// --- synth sequence ---------------------------------------------------------------------------

using SequenceArgs = SynthArgs<synth::SequenceOptions>;

void runSequence(const SequenceArgs& args, const Globals& globals) {
  const synth::SyntheticSequence seq = generateInto(
      "synth sequence", args.out, args.options, globals,
      synth::generateSequence, synth::writeSequence);
  nlohmann::json report = reportHead("synth sequence", args.out, args.options.seed);
  report["frames"] = seq.frames.size();
  report["frame_size"] = {args.options.width, args.options.height};
  report["reference"] = seq.reference;
  report["mosaic_size"] = {seq.mosaic_size.width, seq.mosaic_size.height};
  report["offset"] = {seq.offset.x, seq.offset.y};
  report["occlusion"] = {{"clean", seq.stats.clean},
                         {"minority", seq.stats.minority},
                         {"majority", seq.stats.majority},
                         {"unanimous", seq.stats.unanimous}};
  report["files"] = {{"frames", "frames/"},
                     {"facade", "truth/facade.png"},
                     {"homographies", "truth/homographies.json"},
                     {"occlusion_count", "truth/occlusion_count.png"},
                     {"coverage", "truth/coverage.png"},
                     {"frame_masks", "truth/frame_masks/"}};
  const std::string text = "synth sequence: " + std::to_string(seq.frames.size()) + " frames " +
                           std::to_string(args.options.width) + "x" +
                           std::to_string(args.options.height) + " -> " + args.out +
                           " (mosaic " + std::to_string(seq.mosaic_size.width) + "x" +
                           std::to_string(seq.mosaic_size.height) + ", reference frame " +
                           std::to_string(seq.reference) + "; occluded timelines: minority " +
                           percent(seq.stats.minority) + ", majority " +
                           percent(seq.stats.majority) + ", all " +
                           percent(seq.stats.unanimous) + ")";
  emitReport(globals, report, text);
}

void registerSequence(CLI::App* synth, const Globals& globals) {
  auto args = std::make_shared<SequenceArgs>();
  auto* cmd = synth->add_subcommand(
      "sequence",
      "Facade video: camera translating along a planar facade, occluders at their own depths "
      "(minority/majority/unanimous occlusion), exposure changes. Writes frames/frame_NNN.png, "
      "truth/facade.png, truth/homographies.json (frame->mosaic, row-major), "
      "truth/occlusion_count.png, truth/coverage.png, truth/frame_masks/");
  addCommon(cmd, args->out, args->options.seed);
  cmd->add_option("--frames", args->options.frames, "Number of frames N (reference ceil(N/2)-1)")
      ->capture_default_str();
  addImageSize(cmd, args->options.width, args->options.height, "Frame");
  cmd->add_option("--occluders", args->options.occluders,
                  "Occluders K (tree, van, sign, pole, then tree, car, pole, sign, ...)")
      ->capture_default_str();
  cmd->add_option("--rows", args->options.rows, "Floors of windows")->capture_default_str();
  cmd->add_option("--gain-jitter", args->options.gain_jitter,
                  "Per-frame exposure gain range +-j")
      ->capture_default_str();
  cmd->add_option("--noise", args->options.noise_sigma, "Sensor noise sigma (grey levels)")
      ->capture_default_str();
  cmd->callback([args, &globals] { runSequence(*args, globals); });
}

// --- synth facade -----------------------------------------------------------------------------

using FacadeArgs = SynthArgs<synth::FacadeSceneOptions>;

void runFacade(const FacadeArgs& args, const Globals& globals) {
  const synth::FacadeScene scene = generateInto("synth facade", args.out, args.options, globals,
                                                synth::generateFacadeScene, synth::writeFacadeScene);
  nlohmann::json report = reportHead("synth facade", args.out, args.options.seed, scene.image);
  report["rows"] = scene.rows;
  report["cols"] = scene.cols;
  report["windows"] = scene.windows.size();
  report["grammar_leaves"] = scene.grammar.leafCount();
  report["perspective_deg"] = args.options.perspective_deg;
  report["occluders"] = scene.occluder_kinds;
  report["files"] = {{"image", "image.png"},
                     {"truth", "truth.json"},
                     {"wall_mask", "wall_mask.png"},
                     {"occluder_mask", "occluder_mask.png"}};
  char text[512];
  std::snprintf(text, sizeof text,
                "synth facade: %dx%d image of %dx%d windows (%d panes each, %s wall, %.0f deg, "
                "%zu occluders) -> %s",
                scene.image.cols, scene.image.rows, scene.rows, scene.cols,
                scene.grammar.leafCount(), scene.wall_style.c_str(), args.options.perspective_deg,
                scene.occluder_kinds.size(), args.out.c_str());
  emitReport(globals, report, text);
}

void registerFacade(CLI::App* synth, const Globals& globals) {
  auto args = std::make_shared<FacadeArgs>();
  auto* cmd = synth->add_subcommand(
      "facade",
      "One facade photograph: windows on a near-regular grid with split-grammar interiors, "
      "optional perspective and occluders. Writes image.png, truth.json (window quads TL,BL,BR,"
      "TR; right/up lattice edges; grammar; rectifying homography), wall_mask.png, "
      "occluder_mask.png");
  addCommon(cmd, args->out, args->options.seed);
  cmd->add_option("--rows", args->options.rows, "Floors of windows R")->capture_default_str();
  cmd->add_option("--cols", args->options.cols, "Windows per floor C")->capture_default_str();
  cmd->add_option("--perspective", args->options.perspective_deg,
                  "View rotation about the vertical axis, degrees [-45, 45]")
      ->capture_default_str();
  cmd->add_option("--occluders", args->options.occluders,
                  "Occluders K (tree, pole, sign, car, ...)")
      ->capture_default_str();
  addImageSize(cmd, args->options.width, args->options.height);
  cmd->add_option("--noise", args->options.noise_sigma, "Sensor noise sigma (grey levels)")
      ->capture_default_str();
  cmd->callback([args, &globals] { runFacade(*args, globals); });
}

// --- synth aerial -----------------------------------------------------------------------------

struct AerialArgs {
  std::string out;
  GpsNoiseArgs gps{"ar1"};
  synth::AerialOptions options;
};

void runAerial(const AerialArgs& a, const Globals& globals) {
  AerialArgs args = a;
  const synth::GpsNoiseOptions noise = gpsNoiseFromArgs(a.gps);
  if (noise.model == synth::GpsNoiseModel::Measured) {
    args.options.gps_model = synth::GpsNoiseModel::Measured;
    args.options.measured_noise = noise;
  } else {
    args.options.gps_model = synth::GpsNoiseModel::Ar1;
    args.options.gps_sigma = noise.sigma_m;
  }
  const synth::AerialScene scene = generateInto(
      "synth aerial", args.out, args.options, globals,
      synth::generateAerial, [&](const synth::AerialScene& s, const std::filesystem::path& dir) { synth::writeAerial(s, args.options, dir); });
  int concave = 0, outliers = 0, outage = 0;
  for (const auto& b : scene.buildings) concave += b.shape != "rect";
  for (const auto& f : scene.fixes) outliers += f.outlier, outage += f.in_outage;
  nlohmann::json report = reportHead("synth aerial", args.out, args.options.seed, scene.image);
  report["metres_per_pixel"] = args.options.metres_per_pixel;
  report["crs"] = scene.crs;
  report["buildings"] = scene.buildings.size();
  report["concave_buildings"] = concave;
  report["roads"] = scene.roads.size();
  report["gps"] = {{"fixes", scene.fixes.size() - static_cast<std::size_t>(outage)},
                   {"model", args.gps.model},
                   {"sigma_m", noise.sigma_m},
                   {"outliers", outliers},
                   {"outage_s", outage}};
  report["files"] = {{"image", "aerial.png"},          {"world_file", "aerial.pgw"},
                     {"prj", "aerial.prj"},
                     {"footprints", "footprints.geojson"}, {"roads", "roads.geojson"},
                     {"gps", "gps.gpx"},               {"truth_gpx", "truth_track.gpx"},
                     {"truth_geojson", "truth_track.geojson"},
                     {"truth", "truth/aerial_truth.json"}};
  char text[512];
  std::snprintf(text, sizeof text,
                "synth aerial: %dx%d map at %.2f m/px, %zu roads, %zu buildings (%d concave), "
                "%zu GPS fixes (sigma %.1f m, %d outliers, %d s outage) -> %s",
                scene.image.cols, scene.image.rows, args.options.metres_per_pixel,
                scene.roads.size(), scene.buildings.size(), concave,
                scene.fixes.size() - static_cast<std::size_t>(outage), noise.sigma_m,
                outliers, outage, args.out.c_str());
  emitReport(globals, report, text);
}

void registerAerial(CLI::App* synth, const Globals& globals) {
  auto args = std::make_shared<AerialArgs>();
  auto* cmd = synth->add_subcommand(
      "aerial",
      "Aerial map (~1 m/px) with dark/bright roads, buildings (incl. L/U-shaped), trees and "
      "shadows. Writes aerial.png + aerial.pgw/.prj (EPSG:32617), footprints.geojson (properties.id, height), roads.geojson (kind, width), gps.gpx "
      "(noise, outliers, outage), truth_track.gpx/.geojson, truth/");
  addCommon(cmd, args->out, args->options.seed);
  args->gps.ar1_sigma = args->options.gps_sigma;
  addGpsNoiseOptions(cmd, args->gps);
  cmd->add_option("--gps-outliers", args->options.gps_outliers,
                  "ar1 model: number of outlier fixes (30-80 m)")
      ->capture_default_str();
  cmd->add_option("--outage", args->options.outage_s, "GPS outage length, seconds")
      ->capture_default_str();
  cmd->add_option("--speed", args->options.speed, "Driving speed, m/s (fixes at 1 Hz)")
      ->capture_default_str();
  addImageSize(cmd, args->options.width, args->options.height);
  cmd->add_option("--mpp", args->options.metres_per_pixel, "Metres per pixel")
      ->capture_default_str();
  cmd->callback([args, &globals] { runAerial(*args, globals); });
}

// --- synth nrt --------------------------------------------------------------------------------

using NrtArgs = SynthArgs<synth::NrtOptions>;

void runNrt(const NrtArgs& args, const Globals& globals) {
  const synth::NrtScene scene = generateInto("synth nrt", args.out, args.options, globals,
                                             synth::generateNrt, synth::writeNrt);
  nlohmann::json report = reportHead("synth nrt", args.out, args.options.seed, scene.image);
  report["rows"] = scene.rows;
  report["cols"] = scene.cols;
  report["deform"] = scene.deform;
  report["nodes"] = scene.nodes.size();
  report["missing"] = scene.missing.size();
  report["distractors"] = scene.distractors.size();
  report["edges"] = scene.right_edges.size() + scene.up_edges.size();
  report["files"] = {{"image", "image.png"}, {"truth", "truth.json"}};
  char text[512];
  std::snprintf(text, sizeof text,
                "synth nrt: %dx%d %s lattice of %dx%d texels (%zu present, %zu missing, %zu "
                "distractors, %zu edges) -> %s",
                scene.image.cols, scene.image.rows, scene.deform.c_str(), scene.rows, scene.cols,
                scene.nodes.size(), scene.missing.size(), scene.distractors.size(),
                scene.right_edges.size() + scene.up_edges.size(), args.out.c_str());
  emitReport(globals, report, text);
}

void registerNrt(CLI::App* synth, const Globals& globals) {
  auto args = std::make_shared<NrtArgs>();
  auto* cmd = synth->add_subcommand(
      "nrt",
      "Near-regular dot texture (thesis Figs. 5.28-5.29): a rigid or smoothly deformed lattice "
      "of texels with missing texels, distractor blobs and noise. Writes image.png and "
      "truth.json (nodes with grid indices, right/up edges, missing, distractors)");
  addCommon(cmd, args->out, args->options.seed);
  cmd->add_option("--deform", args->options.deform, "Lattice deformation")
      ->check(CLI::IsMember({"rigid", "smooth"}))
      ->capture_default_str();
  cmd->add_option("--distractors", args->options.distractors, "Distractor blobs off the lattice")
      ->capture_default_str();
  cmd->add_option("--missing", args->options.missing, "Texels left out")->capture_default_str();
  cmd->add_option("--noise", args->options.noise_sigma, "Pixel noise sigma (grey levels)")
      ->capture_default_str();
  cmd->add_option("--rows", args->options.rows, "Lattice rows")->capture_default_str();
  cmd->add_option("--cols", args->options.cols, "Lattice columns")->capture_default_str();
  addImageSize(cmd, args->options.width, args->options.height);
  cmd->callback([args, &globals] { runNrt(*args, globals); });
}

}  // namespace

void registerSynthCommands(CLI::App& app, const Globals& globals) {
  auto* synth = app.add_subcommand("synth", "Generate synthetic scenes with ground truth");
  synth->require_subcommand(1);
  registerSequence(synth, globals);
  registerFacade(synth, globals);
  registerAerial(synth, globals);
  registerNrt(synth, globals);
}

}  // namespace fl::cli
