// End-to-end test of `facadelab-cli lattice` with the learned window evidence: the shipped
// model is found without options, lattice.json "windows" holds the windows of every lattice
// (checked against the synth truth of samples/facade), `--evidence none` is the thesis's path,
// a missing model falls back with a warning, and an image without windows is not refused
// (lattice.json with 0 windows and a message, exit 0, a warning on stderr). `eval lattice
// --losses` puts every missed window of a small labelled set in one stage.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/cli/cli_test_util.h"

namespace {

namespace fs = std::filesystem;
const fs::path kWork = fs::path(FACADELAB_CLI_WORK) / "lattice_cli";
const std::string kCli = FACADELAB_CLI;
const fs::path kSample = fs::path(FACADELAB_SOURCE_DIR) / "samples" / "facade";

using fl::clitest::boxOf;
using fl::clitest::readJson;

int run(const std::string& args, std::string* err = nullptr) { return fl::clitest::runCli(kCli, kWork, args, err); }

double iou(const cv::Rect2d& a, const cv::Rect2d& b) { return fl::clitest::rectIou(a, b); }


// One-to-one greedy matching at IoU 0.5 of lattice.json "windows" (all lattices) with the
// sample's true windows: F1, and the number of true windows found in *tp.
double sampleF1(const nlohmann::json& j, int* tpOut = nullptr) {
  const nlohmann::json truth = readJson(kSample / "truth.json");
  std::vector<cv::Rect2d> t;
  for (const auto& w : truth["windows"]) t.push_back(boxOf(w["corners"]));
  std::vector<char> used(t.size(), 0);
  int tp = 0;
  for (const auto& w : j["windows"]) {
    const cv::Rect2d b = boxOf(w["quad"]);
    for (std::size_t k = 0; k < t.size(); ++k)
      if (!used[k] && iou(b, t[k]) >= 0.5) {
        used[k] = 1;
        ++tp;
        break;
      }
  }
  if (tpOut) *tpOut = tp;
  const double p = j["windows"].empty() ? 0.0 : double(tp) / static_cast<double>(j["windows"].size());
  const double r = double(tp) / static_cast<double>(t.size());
  return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
}

// --like x,y,w,h (§5.4 with the learned evidence): one true window of samples/facade as the drawn
// window finds the others; --like with --patch or another tokenizer is a usage error.
TEST(LatticeCli, LikeOneWindowFindsTheOthers) {
  const nlohmann::json truth = readJson(kSample / "truth.json");
  ASSERT_FALSE(truth["windows"].empty());
  const cv::Rect2d b = boxOf(truth["windows"][truth["windows"].size() / 2]["corners"]);
  const std::string like = std::to_string(cvRound(b.x)) + "," + std::to_string(cvRound(b.y)) + "," +
                           std::to_string(cvRound(b.width)) + "," + std::to_string(cvRound(b.height));
  const fs::path out = kWork / "like";
  fs::remove_all(out);
  std::string err;
  ASSERT_EQ(run("lattice \"" + (kSample / "image.png").string() + "\" --seed 1 --like " + like + " --out \"" +
                out.string() + "\"", &err),
            0)
      << err;
  const nlohmann::json j = readJson(out / "lattice.json");
  EXPECT_EQ(j["evidence"]["tokenizer"], "ncc");
  int tp = 0;
  const double f1 = sampleF1(j, &tp);
  std::printf("samples/facade --like %s: %zu windows, %d true, F1 %.3f\n", like.c_str(), j["windows"].size(), tp, f1);
  EXPECT_GE(f1, 0.8);
  EXPECT_EQ(run("lattice \"" + (kSample / "image.png").string() + "\" --like " + like + " --patch " + like +
                " --out \"" + (kWork / "like_bad").string() + "\""),
            2);
  EXPECT_EQ(run("lattice \"" + (kSample / "image.png").string() + "\" --like " + like +
                " --tokenizer rectangles --out \"" + (kWork / "like_bad").string() + "\""),
            2);
}

TEST(LatticeCli, LearnedEvidenceFindsTheSampleFacadeWindows) {
  const fs::path out = kWork / "sample";
  fs::remove_all(out);
  std::string err;
  ASSERT_EQ(run("lattice \"" + (kSample / "image.png").string() + "\" --seed 1 --out \"" + out.string() + "\"", &err), 0)
      << err;
  const nlohmann::json j = readJson(out / "lattice.json");
  EXPECT_EQ(j["evidence"]["kind"], "learned") << "the shipped model is the default";
  int tp = 0;
  const double f1 = sampleF1(j, &tp);
  const std::size_t truths = readJson(kSample / "truth.json")["windows"].size();
  std::printf("samples/facade: %zu windows, %d of %zu true, F1 %.3f\n", j["windows"].size(), tp, truths, f1);
  EXPECT_GE(f1, 0.8);
  for (const auto& w : j["windows"]) EXPECT_TRUE(w.contains("lattice"));
}

TEST(LatticeCli, NoneAndMissingModelAreTheThesisPath) {
  const fs::path out = kWork / "none";
  fs::remove_all(out);
  const std::string img = "\"" + (kSample / "image.png").string() + "\"";
  ASSERT_EQ(run("lattice " + img + " --evidence none --out \"" + out.string() + "\""), 0);
  EXPECT_EQ(readJson(out / "lattice.json")["evidence"]["kind"], "none");
  EXPECT_EQ(readJson(out / "lattice.json")["evidence"]["tokenizer"], "rectangles");
  fs::remove_all(out);
  std::string err;
  ASSERT_EQ(run("lattice " + img + " --model /nonexistent/w.onnx --out \"" + out.string() + "\"", &err), 0);
  EXPECT_NE(err.find("/nonexistent/w.onnx"), std::string::npos) << err;
  EXPECT_EQ(readJson(out / "lattice.json")["evidence"]["kind"], "none");
}

TEST(LatticeCli, AnImageWithoutWindowsIsNotRefused) {
  fs::create_directories(kWork);
  const fs::path img = kWork / "blank.png";
  cv::imwrite(img.string(), cv::Mat(240, 320, CV_8UC3, cv::Scalar(170, 180, 190)));
  for (const char* evidence : {"learned", "none"}) {
    const fs::path out = kWork / (std::string("blank_") + evidence);
    fs::remove_all(out);
    std::string err;
    ASSERT_EQ(run("lattice \"" + img.string() + "\" --evidence " + evidence + " --out \"" + out.string() + "\"", &err), 0)
        << evidence << ": " << err;
    EXPECT_NE(err.find("warning"), std::string::npos) << evidence << ": " << err;
    const nlohmann::json j = readJson(out / "lattice.json");
    EXPECT_TRUE(j["windows"].empty()) << evidence;
    EXPECT_TRUE(j.contains("message")) << evidence;
  }
}

// eval lattice --losses on a two-image Paris-Art-Deco-style set made here (images/ + grey
// labels/, 3 = window): samples/facade with its true windows plus one drawn on bare wall, and
// a blank image with one drawn window, so some windows are missed whatever the detector does.
// The JSON "losses" has every field, and each missed window is put in exactly one stage.
TEST(LatticeCli, EvalLossesPutEveryMissedWindowInOneStage) {
  const fs::path set = kWork / "eval_losses_set";
  fs::remove_all(set);
  fs::create_directories(set / "images");
  fs::create_directories(set / "labels");
  const cv::Mat img = cv::imread((kSample / "image.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  cv::Mat lab(img.size(), CV_8U, cv::Scalar(0));
  int drawn = 0;
  const nlohmann::json truth = readJson(kSample / "truth.json");
  ASSERT_FALSE(truth["windows"].empty());
  for (const auto& w : truth["windows"]) {
    const cv::Rect2d b = boxOf(w["corners"]);
    lab(cv::Rect(cvRound(b.x), cvRound(b.y), cvRound(b.width), cvRound(b.height)) & cv::Rect(0, 0, lab.cols, lab.rows)).setTo(3);
    ++drawn;
  }
  // A window label where the image has none (the top left corner, above the facade's windows).
  lab(cv::Rect(10, 10, 40, 50)).setTo(3);
  ++drawn;
  ASSERT_TRUE(cv::imwrite((set / "images" / "a_facade.png").string(), img));
  ASSERT_TRUE(cv::imwrite((set / "labels" / "a_facade.png").string(), lab));
  cv::Mat blankLab(240, 320, CV_8U, cv::Scalar(0));
  blankLab(cv::Rect(120, 80, 50, 60)).setTo(3);
  ++drawn;
  ASSERT_TRUE(cv::imwrite((set / "images" / "b_blank.png").string(),
                          cv::Mat(240, 320, CV_8UC3, cv::Scalar(170, 180, 190))));
  ASSERT_TRUE(cv::imwrite((set / "labels" / "b_blank.png").string(), blankLab));

  for (const char* evidence : {"learned", "none"}) {
    const fs::path json = kWork / (std::string("eval_losses_") + evidence + ".json");
    const fs::path errFile = kWork / (std::string("eval_losses_") + evidence + ".err");
    const std::string cmd = "\"" + kCli + "\" --json eval lattice --dataset \"" + set.string() +
                            "\" --losses --seed 1 --evidence " + evidence + " > \"" + json.string() + "\" 2> \"" +
                            errFile.string() + "\"";
    const int rc = std::system(cmd.c_str());
    ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << evidence << ": " << cmd;
    const nlohmann::json j = readJson(json);
    ASSERT_TRUE(j.contains("losses")) << evidence << ": " << j.dump();
    const nlohmann::json& L = j["losses"];
    for (const char* k : {"truth", "found", "no_heat", "weak_heat", "token_extent", "token_merged", "grouping",
                          "node_no_window", "false_detections", "false_extent", "orphans", "box"})
      EXPECT_TRUE(L.contains(k)) << evidence << ": losses." << k;
    EXPECT_EQ(L["truth"].get<int>(), drawn) << evidence;
    const int found = L["found"].get<int>();
    EXPECT_GE(found, 1) << evidence << ": samples/facade's windows are found";
    const int missed = L["truth"].get<int>() - found;
    EXPECT_GE(missed, 2) << evidence << ": the two windows drawn on bare wall cannot be found";
    const int stages = L["no_heat"].get<int>() + L["weak_heat"].get<int>() + L["token_extent"].get<int>() +
                       L["token_merged"].get<int>() + L["grouping"].get<int>() + L["node_no_window"].get<int>();
    EXPECT_EQ(stages, missed) << evidence << ": " << L.dump();
    EXPECT_LE(L["false_extent"].get<int>(), L["false_detections"].get<int>()) << evidence;
    ASSERT_TRUE(L["orphans"].is_array()) << evidence;
    EXPECT_EQ(L["orphans"].size(), 6u) << evidence;
    for (const auto& b : L["orphans"]) EXPECT_LE(b["true"].get<int>(), b["tokens"].get<int>()) << evidence;
    if (std::string(evidence) == "none") {  // no heat map: every miss is past the net
      EXPECT_EQ(L["no_heat"].get<int>() + L["weak_heat"].get<int>(), 0) << L.dump();
    }
    std::printf("eval lattice --losses (%s): %s\n", evidence, L.dump().c_str());
  }
}

}  // namespace
