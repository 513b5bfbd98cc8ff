// facadelab-cli bench model: the 3D preview's numbers — software-GL frame time of a campus of
// textured buildings (default: 50 buildings, 4 facades each with 4096x2048 "4K" textures drawn
// from 8 distinct images) rendered by the editor's VTK scene offscreen, and the export time of
// one textured building (OBJ and GLB). A table on stdout (or --json); never a timed test.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "app/cli/command_groups.h"
#include "engine/core/error.h"
#include "engine/model/export.h"
#ifdef FACADELAB_HAVE_VTK
#include "render/model_scene.h"
#endif

namespace fl::cli {

namespace {

struct BenchModelArgs {
  int buildings = 50;
  int texture_width = 4096;
  int texture_height = 2048;
  int distinct = 8;
  int textured_facades = 4;
  int frames = 36;
  std::string size = "1280x800";
  std::string out_dir;  // export target (default: a temp folder, removed)
};

// A facade-like texture: wall colour, window grid, darker joints.
cv::Mat facadeTexture(int w, int h, int seed) {
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::uniform_int_distribution<int> c(60, 220);
  const cv::Scalar wall(c(rng), c(rng), c(rng));
  cv::Mat img(h, w, CV_8UC3, wall);
  const int cols = 8, rows = 4;
  for (int r = 0; r < rows; ++r)
    for (int k = 0; k < cols; ++k) {
      const int x0 = w * k / cols + w / (cols * 5), y0 = h * r / rows + h / (rows * 5);
      cv::rectangle(img, {x0, y0, w / (cols * 2), h / (rows * 2)}, cv::Scalar(70, 60, 50), cv::FILLED);
    }
  return img;
}

std::vector<model::BuildingModel> campus(const BenchModelArgs& a, std::vector<cv::Mat>& pool) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> side(12, 30), height(8, 30);
  std::vector<model::BuildingModel> out;
  const int perRow = static_cast<int>(std::ceil(std::sqrt(a.buildings)));
  for (int b = 0; b < a.buildings; ++b) {
    const double x = (b % perRow) * 45.0, y = (b / perRow) * 45.0;
    const double w = side(rng), d = side(rng);
    geometry::Polygon fp{{{x, y}, {x + w, y}, {x + w, y + d}, {x, y + d}}};
    if (b % 3 == 1)  // every third an L
      fp = geometry::Polygon{{{x, y}, {x + w, y}, {x + w, y + d / 2}, {x + w / 2, y + d / 2}, {x + w / 2, y + d}, {x, y + d}}};
    model::BuildingModel m = model::extrudeFootprint(fp, height(rng), "campus " + std::to_string(b));
    for (int f = 0; f < std::min(a.textured_facades, static_cast<int>(m.facades.size())); ++f) {
      const cv::Mat& img = pool[static_cast<std::size_t>((b * a.textured_facades + f) % a.distinct)];
      model::assignTexture(m, f, {img, {}, "facade_" + std::to_string(f)});
    }
    out.push_back(std::move(m));
  }
  return out;
}

#ifdef FACADELAB_HAVE_VTK
// Only the VTK render timing uses it: unused (-Werror) in the CLI-only build.
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}
#endif

void runBenchModel(const BenchModelArgs& a, const Globals& globals) {
  require(a.buildings >= 1 && a.buildings <= 500, "buildings", "must be in [1, 500]");
  require(a.distinct >= 1 && a.distinct <= 64, "distinct", "must be in [1, 64]");
  require(a.frames >= 1 && a.frames <= 1000, "frames", "must be in [1, 1000]");
  require(a.texture_width >= 16 && a.texture_width <= 8192 && a.texture_height >= 16 &&
              a.texture_height <= 8192,
          "texture-size", "must be 16..8192 pixels per side");
  int w = 0, h = 0;
  if (std::sscanf(a.size.c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16 || w > 8192 || h > 8192)
    throw OptionError("--size", "'" + a.size + "': expected WxH");

  std::vector<cv::Mat> pool;
  for (int i = 0; i < a.distinct; ++i) pool.push_back(facadeTexture(a.texture_width, a.texture_height, i));
  const std::vector<model::BuildingModel> models = campus(a, pool);

  nlohmann::json report;
  report["command"] = "bench model";
  report["buildings"] = a.buildings;
  report["texture_size"] = {a.texture_width, a.texture_height};
  report["distinct_textures"] = a.distinct;
  report["textured_facades_per_building"] = a.textured_facades;
  std::string text;
  char line[256];
#ifdef FACADELAB_HAVE_VTK
  const render::RenderTiming t = render::timeRenderOffscreen(models, {w, h}, a.frames);
  const double med = median(t.frame_ms);
  const double worst = *std::max_element(t.frame_ms.begin(), t.frame_ms.end());
  report["render"] = {{"size", {w, h}}, {"renderer", t.renderer}, {"actors", t.actors},
                      {"gl_textures", t.textures}, {"first_frame_ms", t.first_ms},
                      {"median_frame_ms", med}, {"worst_frame_ms", worst},
                      {"fps_median", med > 0 ? 1000.0 / med : 0.0}, {"frames", a.frames}};
  std::snprintf(line, sizeof line,
                "campus: %d buildings, %d textured facades per building, %d distinct %dx%d textures\n"
                "render %dx%d offscreen on %s: %d actors, %d GL textures\n",
                a.buildings, a.textured_facades, a.distinct, a.texture_width, a.texture_height, w, h,
                t.renderer.empty() ? "?" : t.renderer.c_str(), t.actors, t.textures);
  text += line;
  std::snprintf(line, sizeof line, "%-28s %12s\n", "measure", "value");
  text += line;
  std::snprintf(line, sizeof line, "%-28s %9.1f ms\n", "first frame (uploads)", t.first_ms);
  text += line;
  std::snprintf(line, sizeof line, "%-28s %9.1f ms\n", "frame, median (orbit)", med);
  text += line;
  std::snprintf(line, sizeof line, "%-28s %9.1f ms\n", "frame, worst", worst);
  text += line;
  const double cpuMed = median(t.frame_cpu_ms);
  std::snprintf(line, sizeof line, "%-28s %9.1f ms\n", "frame CPU, all threads, med", cpuMed);
  text += line;
  report["render"]["median_frame_cpu_ms"] = cpuMed;
  std::snprintf(line, sizeof line, "%-28s %9.1f fps\n", "frame rate (median)", med > 0 ? 1000.0 / med : 0.0);
  text += line;
#else
  text += "render: not measured (built without VTK)\n";
#endif
  // Export of one textured building (its textured facades at the bench texture size).
  const bool temp = a.out_dir.empty();
  const std::filesystem::path dir = temp ? std::filesystem::temp_directory_path() /
                                               ("facadelab_bench_model_" + std::to_string(::getpid()))
                                         : std::filesystem::path(a.out_dir);
  std::filesystem::create_directories(dir);
  for (const char* ext : {"obj", "glb"}) {
    const auto t0 = std::chrono::steady_clock::now();
    const model::ExportResult r = model::writeModel(models.front(), dir / (std::string("building.") + ext));
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::uintmax_t bytes = 0;
    for (const auto& f : r.files) bytes += std::filesystem::file_size(f);
    report["export"][ext] = {{"ms", ms}, {"files", r.files.size()}, {"bytes", bytes}};
    std::snprintf(line, sizeof line, "%-28s %9.1f ms  (%zu files, %.1f MB)\n",
                  (std::string("export one building .") + ext).c_str(), ms, r.files.size(), bytes / 1e6);
    text += line;
  }
  if (temp) std::filesystem::remove_all(dir);
  emitReport(globals, report, text);
}

}  // namespace

void registerBenchModelCommand(CLI::App& app, const Globals& globals) {
  CLI::App* bench = benchCommand(app);
  auto args = std::make_shared<BenchModelArgs>();
  CLI::App* cmd = bench->add_subcommand(
      "model",
      "Software-GL frame time of a textured campus in the editor's VTK scene "
      "(offscreen, needs an X display: xvfb-run) and the export time of one textured building");
  cmd->add_option("--buildings", args->buildings, "Buildings")->capture_default_str();
  cmd->add_option("--texture-width", args->texture_width, "Texture width")->capture_default_str();
  cmd->add_option("--texture-height", args->texture_height, "Texture height")->capture_default_str();
  cmd->add_option("--distinct", args->distinct, "Distinct texture images shared by the facades")->capture_default_str();
  cmd->add_option("--textured-facades", args->textured_facades, "Textured facades per building")->capture_default_str();
  cmd->add_option("--frames", args->frames, "Timed frames (one orbit)")->capture_default_str();
  cmd->add_option("--size", args->size, "Render size WxH")->capture_default_str();
  cmd->add_option("--out-dir", args->out_dir, "Keep the exported building here (default: temp, removed)");
  cmd->callback([args, &globals] { runBenchModel(*args, globals); });
}

}  // namespace fl::cli
