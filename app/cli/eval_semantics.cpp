// The dataset helpers of eval segment / eval complete / eval scrub / train-wall (declared in
// eval_semantics.h, where the layouts are described).
#include "app/cli/eval_semantics.h"

#include <cstdio>

namespace fl::cli::evalsem {

namespace fs = std::filesystem;

// CMP classes of the wall's own material (cornice, sill, deco, molding, pillar): §6.3's wall
// cluster takes them, the "facade" label does not.
const std::vector<cv::Vec3b> kCmpWallMaterial = {{255, 255, 0}, {170, 255, 85}, {0, 170, 255}, {0, 85, 255}, {0, 0, 255}};

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, ',')) f.push_back(item);
  return f;
}

cv::Mat colourMask(const cv::Mat& labels, const cv::Vec3b& c) {
  cv::Mat m;
  cv::inRange(labels, cv::Scalar(c[0] - 2, c[1] - 2, c[2] - 2), cv::Scalar(c[0] + 2, c[1] + 2, c[2] + 2), m);
  return m;
}

Dataset loadDataset(const std::string& path, int limit) {
  const fs::path dir(path);
  if (!fs::is_directory(dir)) throw InputError(path, "the dataset folder does not exist");
  Dataset ds;
  if (isCmpFacadeBase(dir)) {
    ds.kind = Dataset::Kind::Cmp;
    for (auto& a : readCmpFacadeBase(dir)) ds.samples.push_back({a.name, "cmp", a.image, a.labels, std::move(a.windows)});
  } else if (isLabelMapSet(dir)) {
    ds.kind = Dataset::Kind::LabelMe;
    std::map<std::string, std::string> groups;
    if (fs::exists(dir / "subset.csv")) {
      std::ifstream in(dir / "subset.csv");
      std::string line;
      std::getline(in, line);
      while (std::getline(in, line)) {
        const auto f = splitCsv(line);
        if (f.size() >= 2) groups[f[0]] = f[1];
      }
    }
    for (auto& a : listLabelMapSet(dir)) {
      const auto g = groups.find(a.name);
      ds.samples.push_back({a.name, g != groups.end() ? g->second : "all", a.image, a.labels, {}});
    }
    // Paris Art-Deco: the same layout, class ids in a one-channel map (LabelMeFacade: colours).
    if (!ds.samples.empty() && io::loadImageRaw(ds.samples.front().labels).channels() == 1) ds.kind = Dataset::Kind::Paris;
  } else {
    throw InputError(path, "not a known dataset layout: expected objects_px.csv + base/ (CMP facade base) or "
                           "images/ + labels/ (LabelMeFacade)");
  }
  if (ds.samples.empty()) throw InputError(path, "no annotated images found");
  if (limit > 0 && static_cast<int>(ds.samples.size()) > limit) ds.samples.resize(static_cast<std::size_t>(limit));
  return ds;
}

std::vector<cv::Rect2d> labelWindows(const cv::Mat& labels) {
  return colourComponents(labels, kLmWindow, 2, 5e-4 * static_cast<double>(labels.total()));
}

double maskIou(const cv::Mat& a, const cv::Mat& b) {
  const double i = cv::countNonZero(a & b), u = cv::countNonZero(a | b);
  return u > 0 ? i / u : 1.0;
}

double rectIou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double i = (a & b).area();
  const double u = a.area() + b.area() - i;
  return u > 0 ? i / u : 0.0;
}

cv::Rect maskBox(const cv::Mat& m) {
  std::vector<cv::Point> pts;
  cv::findNonZero(m, pts);
  return pts.empty() ? cv::Rect() : cv::boundingRect(pts);
}

Truth truthOf(const Dataset& ds, const Sample& s, const cv::Mat& labels, bool parisOpenings) {
  Truth t;
  if (ds.kind == Dataset::Kind::Cmp) {
    t.wall = colourMask(labels, kCmpFacade);
    t.material = t.wall.clone();
    for (const auto& c : kCmpWallMaterial) t.material |= colourMask(labels, c);
    t.facade = ~colourMask(labels, kCmpBackground);
    t.valid = cv::Mat(labels.size(), CV_8U, cv::Scalar(255));
    t.windows = s.windows;
  } else if (ds.kind == Dataset::Kind::LabelMe) {
    t.wall = colourMask(labels, kLmBuilding);
    t.material = t.wall | colourMask(labels, kLmWindow) | colourMask(labels, kLmDoor);
    t.facade = t.material;
    t.valid = cv::Mat(labels.size(), CV_8U, cv::Scalar(255));
    t.windows = labelWindows(labels);
  } else {
    cv::Mat id;
    cv::extractChannel(labels, id, 0);
    t.wall = id == kParisWall;
    t.facade = (id != kParisSky) & (id != kParisRoof) & (id != kParisVoid);
    t.material = t.facade.clone();
    t.valid = id != kParisVoid;
    t.windows = colourComponents(labels, cv::Vec3b(kParisWindow, kParisWindow, kParisWindow), 0,
                                 5e-4 * static_cast<double>(labels.total()));
    if (parisOpenings) t.windows = semantics::windowOpenings(id == kParisBalcony, id == kParisVoid, std::move(t.windows));
  }
  return t;
}

semantics::WallTrainingImage trainingImage(const cv::Mat& image, const Truth& t, int longSide) {
  semantics::WallTrainingImage w;
  w.image = semantics::wallEvidenceScale(image, longSide);
  cv::resize(t.wall, w.wall, w.image.size(), 0, 0, cv::INTER_NEAREST);
  cv::resize(t.valid, w.valid, w.image.size(), 0, 0, cv::INTER_NEAREST);
  return w;
}

fs::path defaultModelDir() {
  const fs::path p = semantics::defaultWallModelPath();
  if (!p.empty()) return p.parent_path();
  const auto w = lattice::findWindowModel();
  return w ? w->parent_path() : fs::path("resources/models");
}

LearnedModels loadLearnedModels(const fs::path& dir, int folds, bool wall, bool windows, bool cmp) {
  LearnedModels m;
  m.folds = folds;
  auto loadWall = [](const fs::path& p) { return std::make_shared<const semantics::WallEvidence>(semantics::WallEvidence::load(p)); };
  if (wall) {
    if (fs::exists(dir / "wall.onnx")) m.wall_all = loadWall(dir / "wall.onnx");
    if (folds >= 2) {
      m.wall_fold = readFolds(dir / "wall_folds.csv");
      for (int k = 0; k < folds; ++k) m.wall.push_back(loadWall(dir / ("wall_fold" + std::to_string(k) + ".onnx")));
    } else if (!m.wall_all) {
      throw InputError((dir / "wall.onnx").string(), "no wall model there (scripts/train_wall.py)");
    }
  }
  if (windows) {
    if (fs::exists(dir / "windows.onnx")) m.windows_all = lattice::WindowModel::load(dir / "windows.onnx");
    if (folds >= 2 && fs::exists(dir / "windows_folds.csv")) {
      m.window_fold = readFolds(dir / "windows_folds.csv");
      for (int k = 0; k < folds; ++k)
        m.windows.push_back(lattice::WindowModel::load(dir / ("windows_fold" + std::to_string(k) + ".onnx")));
    } else if (!m.windows_all) {
      throw InputError((dir / "windows.onnx").string(), "no window model there (scripts/train_windows.py)");
    } else if (cmp) {
      std::fprintf(stderr, "warning: CMP scored with one window model (trained on CMP); use --folds K\n");
    }
  }
  return m;
}

}  // namespace fl::cli::evalsem
