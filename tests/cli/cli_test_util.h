// Helpers of the CLI end-to-end tests that run the real binary and read only what it wrote.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

namespace fl::clitest {

// Runs `cli -q args` with stdout discarded and stderr kept in `work`/stderr.txt; returns the
// exit code (-1 when the process did not exit normally) and stderr in `err`.
inline int runCli(const std::string& cli, const std::filesystem::path& work, const std::string& args,
                  std::string* err = nullptr) {
  std::filesystem::create_directories(work);
  const std::filesystem::path errFile = work / "stderr.txt";
  const std::string cmd = "\"" + cli + "\" -q " + args + " > /dev/null 2> \"" + errFile.string() + "\"";
  const int rc = std::system(cmd.c_str());
  if (err) {
    std::ifstream in(errFile);
    std::stringstream ss;
    ss << in.rdbuf();
    *err = ss.str();
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

inline nlohmann::json readJson(const std::filesystem::path& p) {
  std::ifstream in(p);
  EXPECT_TRUE(in.good()) << p;
  return nlohmann::json::parse(in);
}

// The axis-aligned box of a JSON quad [[x, y], ...].
inline cv::Rect2d boxOf(const nlohmann::json& quad) {
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (const auto& p : quad) {
    x0 = std::min(x0, p[0].get<double>()), x1 = std::max(x1, p[0].get<double>());
    y0 = std::min(y0, p[1].get<double>()), y1 = std::max(y1, p[1].get<double>());
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

inline double rectIou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double i = (a & b).area();
  return i / (a.area() + b.area() - i);
}

}  // namespace fl::clitest
