// facadelab-cli export-model: the thesis's end product (§1.1, §2.1) — a building footprint
// extruded to its height, clean facade texture maps on its facades, written as OBJ (+ MTL +
// PNG textures) or binary glTF. Same engine code as the editor's 3D view.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "app/cli/cli_common.h"
#include "engine/aerial/map.h"
#include "engine/core/error.h"
#include "engine/io/geojson.h"
#include "engine/io/image_io.h"
#include "engine/model/export.h"
#ifdef FACADELAB_HAVE_VTK
#include "render/model_scene.h"
#endif

namespace fl::cli {

namespace {

struct ModelArgs {
  std::string footprints;
  std::string building;
  double height = NAN;
  std::vector<std::string> textures;
  std::string out;
  std::string screenshot;
  std::string screenshot_size = "800x600";
};

struct TextureSpec {
  int facade = 0;
  std::string file;
  std::vector<cv::Point2d> corners;
};

// "FACADE=file.png" or "FACADE=file.png,x1,y1,x2,y2,x3,y3,x4,y4" (corners TL, TR, BR, BL in
// texture pixels). Numbers are taken from the right, so a file name may contain commas.
TextureSpec parseTexture(const std::string& spec) {
  const auto eq = spec.find('=');
  if (eq == std::string::npos || eq == 0)
    throw OptionError("--texture", "'" + spec + "': expected FACADE_INDEX=clean.png[,x1,y1,...,x4,y4]");
  TextureSpec t;
  try {
    std::size_t used = 0;
    t.facade = std::stoi(spec.substr(0, eq), &used);
    if (used != eq) throw std::invalid_argument("index");
  } catch (const std::exception&) {
    throw OptionError("--texture", "'" + spec + "': the facade index must be an integer");
  }
  std::string rest = spec.substr(eq + 1);
  std::vector<std::string> parts;
  std::stringstream s(rest);
  for (std::string p; std::getline(s, p, ',');) parts.push_back(p);
  if (parts.size() >= 9) {
    std::vector<double> v;
    bool numeric = true;
    for (std::size_t i = parts.size() - 8; i < parts.size(); ++i) {
      try {
        std::size_t used = 0;
        v.push_back(std::stod(parts[i], &used));
        if (used != parts[i].size()) numeric = false;
      } catch (const std::exception&) {
        numeric = false;
      }
    }
    if (numeric) {
      for (int k = 0; k < 4; ++k) t.corners.emplace_back(v[static_cast<std::size_t>(2 * k)], v[static_cast<std::size_t>(2 * k + 1)]);
      rest = rest.substr(0, rest.size() - [&] {
        std::size_t n = 0;
        for (std::size_t i = parts.size() - 8; i < parts.size(); ++i) n += parts[i].size() + 1;
        return n;
      }());
    }
  } else if (parts.size() > 1 && parts.size() != 9) {
    bool anyNumber = false;
    for (std::size_t i = 1; i < parts.size(); ++i) {
      char* end = nullptr;
      std::strtod(parts[i].c_str(), &end);
      anyNumber = anyNumber || (end && *end == '\0' && !parts[i].empty());
    }
    if (anyNumber)
      throw OptionError("--texture", "'" + spec + "': corners need 8 numbers (x1,y1,...,x4,y4: "
                                     "top-left, top-right, bottom-right, bottom-left)");
  }
  t.file = rest;
  if (t.file.empty()) throw OptionError("--texture", "'" + spec + "': no texture file");
  return t;
}

#ifdef FACADELAB_HAVE_VTK
cv::Size parseScreenshotSize(const std::string& wh) {
  int w = 0, h = 0;
  char x = 0, rest = 0;
  std::istringstream in(wh);
  if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || (in >> rest) || w < 16 || h < 16 ||
      w > 8192 || h > 8192)
    throw OptionError("--screenshot-size", "'" + wh + "': expected WxH, 16..8192 pixels per side");
  return {w, h};
}
#endif

void runExportModel(const ModelArgs& args, const Globals& globals) {
  const std::string ext = std::filesystem::path(args.out).extension().string();
  if (ext != ".obj" && ext != ".glb")
    throw OptionError("--out", "'" + args.out + "': the extension chooses the format: .obj or .glb");
  if (!std::isnan(args.height) && !(args.height > 0))
    throw OptionError("--height", "must be a positive number of metres");
  std::vector<TextureSpec> specs;
  for (const auto& s : args.textures) specs.push_back(parseTexture(s));

  const auto t0 = std::chrono::steady_clock::now();
  io::FeatureCollection fc = io::readGeoJson(args.footprints);
  // RFC 7946 footprints (lon/lat) are modelled in metres of a local frame about them.
  aerial::featuresToLocalMetres(fc);
  model::BuildingModel m =
      model::buildingFromFootprints(fc, args.building, args.height, args.footprints);
  for (const auto& spec : specs) {
    model::FacadeTexture tex;
    tex.image = io::loadImage(spec.file);
    tex.corners = spec.corners;
    tex.name = "facade_" + std::to_string(spec.facade);
    try {
      model::assignTexture(m, spec.facade, tex);
    } catch (const InputError& e) {
      throw InputError(spec.file, e.message());
    }
  }
  const double buildMs =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  // The render comes first: without a display nothing is written at all.
  double shotMs = 0.0;
  cv::Mat shot;
  if (!args.screenshot.empty()) {
#ifdef FACADELAB_HAVE_VTK
    const auto s0 = std::chrono::steady_clock::now();
    shot = render::renderModelsOffscreen({m}, {}, parseScreenshotSize(args.screenshot_size));
    shotMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - s0).count();
#else
    throw OptionError("--screenshot", "this facadelab-cli was built without VTK (FACADELAB_BUILD_UI=OFF)");
#endif
  }
  const auto w0 = std::chrono::steady_clock::now();
  const model::ExportResult written = model::writeModel(m, args.out);
  const double ms = buildMs +
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count();
  if (!shot.empty()) io::writeImage(args.screenshot, shot);  // atomic

  const model::MeshStats stats = model::meshStats(m);
  nlohmann::json report;
  report["command"] = "export-model";
  report["building"] = m.id;
  report["height_m"] = m.height;
  report["origin"] = {m.origin.x, m.origin.y};
  report["facades"] = m.facades.size();
  report["textured_facades"] = nlohmann::json::array();
  for (const auto& [facade, tex] : m.textures)
    report["textured_facades"].push_back({{"facade", facade}, {"size", {tex.image.cols, tex.image.rows}}});
  report["vertices"] = stats.vertices;
  report["triangles"] = stats.triangles;
  report["watertight"] = stats.watertight();
  report["volume_m3"] = stats.volume;
  report["files"] = nlohmann::json::array();
  for (const auto& f : written.files) report["files"].push_back(f.string());
  report["elapsed_ms"] = ms;
  if (!args.screenshot.empty()) {
    report["screenshot"] = args.screenshot;
    report["screenshot_ms"] = shotMs;
  }
  char line[256];
  std::snprintf(line, sizeof line,
                "building %s: %zu facades (%zu textured), height %.1f m, %d triangles, %s, %.0f ms\n",
                m.id.c_str(), m.facades.size(), m.textures.size(), m.height, stats.triangles,
                stats.watertight() ? "watertight" : "NOT watertight", ms);
  std::string text = line;
  text += "wrote";
  for (const auto& f : written.files) text += " " + f.filename().string();
  if (!args.screenshot.empty()) text += "\nscreenshot " + args.screenshot;
  emitReport(globals, report, text);
}

}  // namespace

void registerModelCommands(CLI::App& app, const Globals& globals) {
  auto args = std::make_shared<ModelArgs>();
  CLI::App* cmd = app.add_subcommand(
      "export-model",
      "Extrude a building footprint to its height (one facade per footprint edge, flat roof, "
      "closed mesh) and put clean facade texture maps on its facades (thesis §1.1). Writes OBJ "
      "(+ .mtl + PNG textures beside it) or binary glTF (.glb, textures embedded), y-up metres "
      "centred on the footprint. Facade i is footprint edge i -> i+1 of the counter-clockwise "
      "footprint (the --json report lists them).");
  cmd->add_option("--footprints", args->footprints, "GeoJSON footprints (properties.id, .height)")
      ->required()->check(CLI::ExistingFile);
  cmd->add_option("--building", args->building, "Footprint id (properties.id)")->required();
  cmd->add_option("--height", args->height, "Height in metres (default: the footprint's height property)");
  cmd->add_option("--texture", args->textures,
                  "FACADE_INDEX=clean.png[,x1,y1,x2,y2,x3,y3,x4,y4]: the facade's corners on the "
                  "texture (top-left, top-right, bottom-right, bottom-left; default the whole "
                  "image). Repeatable.");
  cmd->add_option("--out", args->out, "model.obj or model.glb (written atomically)")->required();
  cmd->add_option("--screenshot", args->screenshot,
                  "Also render the textured model offscreen (VTK, default three-quarter view) to "
                  "this PNG, for headless checks; needs an X display (xvfb-run)");
  cmd->add_option("--screenshot-size", args->screenshot_size, "WxH of --screenshot (default 800x600)");
  cmd->callback([args, &globals] { runExportModel(*args, globals); });
}

}  // namespace fl::cli
