#include "app/cli/cli_common.h"

#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>
#include <stop_token>

namespace fl::cli {

namespace {
std::stop_source* g_stop = nullptr;
extern "C" void onSigint(int) {
  if (g_stop) g_stop->request_stop();
}
}  // namespace

struct CliJob::State {
  Globals globals;
  std::string title;
  bool tty = false;
  std::stop_source stop;
  std::mutex mutex;
  std::string lastStage;
  int lastDecile = -1;
  std::chrono::steady_clock::time_point lastDraw{};
  bool drewBar = false;
};

CliJob::CliJob(const Globals& globals, std::string title) : state_(new State) {
  state_->globals = globals;
  state_->title = std::move(title);
  state_->tty = ::isatty(STDERR_FILENO) != 0;
  g_stop = &state_->stop;
  std::signal(SIGINT, onSigint);
  State* s = state_;
  JobSinks sinks;
  sinks.progress = [s](double f, const std::string& stage) {
    if (s->globals.quiet) return;
    std::lock_guard lock(s->mutex);
    const int pct = static_cast<int>(f * 100.0 + 0.5);
    if (s->tty) {
      const auto now = std::chrono::steady_clock::now();
      if (stage == s->lastStage && now - s->lastDraw < std::chrono::milliseconds(100) && pct < 100)
        return;
      s->lastDraw = now;
      s->lastStage = stage;
      const int width = 30;
      const int filled = static_cast<int>(f * width + 0.5);
      std::string bar(static_cast<std::size_t>(filled), '#');
      bar.resize(width, '.');
      std::fprintf(stderr, "\r%s [%s] %3d%% %-28.28s", s->title.c_str(), bar.c_str(), pct,
                   stage.c_str());
      std::fflush(stderr);
      s->drewBar = true;
    } else {
      const int decile = pct / 10;
      if (stage == s->lastStage && decile == s->lastDecile) return;
      s->lastStage = stage;
      s->lastDecile = decile;
      std::fprintf(stderr, "%s: %3d%% %s\n", s->title.c_str(), pct, stage.c_str());
    }
  };
  sinks.log = [s](LogLevel level, const std::string& msg) {
    if (s->globals.quiet && level < LogLevel::Warning) return;
    if (level == LogLevel::Debug) return;
    std::lock_guard lock(s->mutex);
    if (s->drewBar) std::fputc('\n', stderr);
    s->drewBar = false;
    std::fprintf(stderr, "%s%s\n", level >= LogLevel::Warning ? "warning: " : "", msg.c_str());
  };
  ctx_ = JobContext(std::move(sinks), state_->stop.get_token());
}

CliJob::~CliJob() {
  finish();
  std::signal(SIGINT, SIG_DFL);
  g_stop = nullptr;
  delete state_;
}

void CliJob::finish() {
  std::lock_guard lock(state_->mutex);
  if (state_->drewBar) std::fputc('\n', stderr);
  state_->drewBar = false;
}

void emitReport(const Globals& globals, const nlohmann::json& report, const std::string& text) {
  if (globals.json) {
    std::cout << report.dump(2) << std::endl;
  } else if (!text.empty()) {
    std::cout << text;
    if (text.back() != '\n') std::cout << '\n';
  }
}

nlohmann::json readJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot be read");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return nlohmann::json::parse(ss.str());
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("is not valid JSON: ") + e.what());
  }
}

WindowQuads readWindowQuads(const std::string& path, bool from_truth, cv::Size image_size,
                            std::size_t min_windows) {
  WindowQuads wq;
  wq.json = readJsonFile(path);
  const auto& j = wq.json;
  const char* key = from_truth ? "corners" : "quad";
  if (!j.is_object() || !j.contains("windows") || !j["windows"].is_array())
    throw InputError(path, "needs a \"windows\" array");
  const char* sizeKey = from_truth ? "image_size" : "image";
  if (j.contains(sizeKey) && j[sizeKey].is_object()) {
    const auto& im = j[sizeKey];
    const int w = im.value("width", image_size.width), h = im.value("height", image_size.height);
    if (w != image_size.width || h != image_size.height)
      throw InputError(path, "the lattice is of a " + std::to_string(w) + "x" + std::to_string(h) +
                                 " image, not " + std::to_string(image_size.width) + "x" +
                                 std::to_string(image_size.height));
  }
  for (std::size_t i = 0; i < j["windows"].size(); ++i) {
    const auto& w = j["windows"][i];
    const std::string where = path + ": windows[" + std::to_string(i) + "]." + key;
    if (!w.is_object() || !w.contains(key) || !w[key].is_array() || w[key].size() != 4)
      throw InputError(where, "needs 4 corners [[x,y] TL, BL, BR, TR]");
    std::array<cv::Point2d, 4> q;
    for (std::size_t c = 0; c < 4; ++c) {
      const auto& p = w[key][c];
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
        throw InputError(where, "corners must be [x, y] numbers");
      q[c] = {p[0].get<double>(), p[1].get<double>()};
    }
    wq.quads.push_back(q);
  }
  if (wq.quads.size() < min_windows)
    throw InputError(path, "has " + std::to_string(wq.quads.size()) + " window(s); at least " +
                               std::to_string(min_windows) + " are needed");
  return wq;
}

nlohmann::json droppedFramesJson(const std::vector<mosaic::DroppedFrame>& dropped) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& d : dropped) j.push_back({{"index", d.index}, {"file", d.name}, {"reason", d.reason}});
  return j;
}

void addFramesAndOutOptions(CLI::App* cmd, std::vector<std::string>& frames, std::string& out) {
  cmd->add_option("FRAMES", frames,
                  "A folder of images (natural order), a video file, or a list of image files")
      ->required();
  cmd->add_option("--out", out, "Output directory (created; written atomically)")->required();
}

void addMemoryBudgetOption(CLI::App* cmd, double& gib) {
  cmd->add_option("--memory-budget", gib,
                  "Memory the job may allocate for buffers sized by the data, in GiB (0: half the "
                  "machine's RAM); a larger need is a clear error before anything is allocated")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

std::int64_t memoryBudgetBytes(double gib) {
  return gib > 0.0 ? static_cast<std::int64_t>(gib * 1073741824.0) : 0;
}

io::ImageSequence loadFrameArguments(const std::vector<std::string>& frames) {
  io::SequenceSource source;
  if (frames.size() == 1) {
    source = io::SequenceSource::fromPath(frames.front());
  } else {
    source.kind = io::SequenceSource::Kind::Files;
    for (const auto& f : frames) source.files.emplace_back(f);
  }
  return io::loadSequence(source);
}

}  // namespace fl::cli
