#include "ui/documents/facade_document.h"

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"
#include "engine/io/json_values.h"
#include "engine/io/project.h"
#include "ui/change_field.h"

namespace fl::ui {

namespace {

// The options of a new document (and of a project that names no tokenizer): the learned window
// evidence when a window model is installed (the tokens of `facadelab-cli lattice`), else the
// thesis's §5.3.1 rectangles. Only the model's presence is checked here; Find Windows loads it.
FacadeOptions defaultFacadeOptions() {
  FacadeOptions o;
  if (lattice::findWindowModel()) o.lattice.tokenizer = lattice::TokenizerKind::Learned;
  return o;
}

}  // namespace

void FacadeOptions::Check() const {
  if (lattice.tokenizer == lattice::TokenizerKind::Learned && !lattice.window_model && !lattice.heatmap) {
    // The document names the learned tokenizer without holding a model: Find Windows loads the
    // installed one when it runs (or falls back to rectangles, saying so), so the other options
    // are checked as they are and the tokenizer choice stays valid.
    lattice::LatticeOptions l = lattice;
    l.tokenizer = lattice::TokenizerKind::Rectangles;
    l.Check();
  } else {
    lattice.Check();
  }
  grammar.Check();
}

nlohmann::json FacadeOptions::latticeJson() const {
  return {{"tokenizer", lattice::toString(lattice.tokenizer)},
          {"max_rectangles", lattice.rectangles.max_rectangles},
          {"tau_theta", lattice.rectangles.tau_theta},
          {"edge_coverage", lattice.rectangles.coverage_threshold},
          {"iterations", lattice.mcmc.iterations},
          {"burn_in", lattice.mcmc.burn_in},
          {"seed", lattice.mcmc.seed},
          {"gamma", lattice.model.gamma},
          {"gamma_points", lattice.model.gamma_points},
          {"beta", lattice.model.beta},
          {"min_lattice_nodes", lattice.min_lattice_nodes}};
}

nlohmann::json FacadeOptions::grammarJson() const {
  return {{"partitions", grammar.partitions}, {"iterations", grammar.iterations},
          {"burn_in", grammar.burn_in}, {"seed", grammar.seed}};
}

FacadeOptions FacadeOptions::fromJson(const nlohmann::json& l, const nlohmann::json& g, const std::string& where) {
  FacadeOptions o = defaultFacadeOptions();  // a stored "tokenizer" is kept below
  if (l.is_object()) {
    const std::string w = where + ".lattice";
    if (l.contains("tokenizer")) {
      if (!l["tokenizer"].is_string()) throw InputError(w + ".tokenizer", "must be a string");
      try {
        o.lattice.tokenizer = lattice::tokenizerFromString(l["tokenizer"].get<std::string>());
      } catch (const fl::Error& e) {
        throw InputError(w + ".tokenizer", e.what());
      }
    }
    o.lattice.rectangles.max_rectangles = io::numberOr<int>(l, "max_rectangles", o.lattice.rectangles.max_rectangles, w);
    o.lattice.rectangles.tau_theta = io::numberOr<double>(l, "tau_theta", o.lattice.rectangles.tau_theta, w);
    o.lattice.rectangles.coverage_threshold =
        io::numberOr<double>(l, "edge_coverage", o.lattice.rectangles.coverage_threshold, w);
    o.lattice.mcmc.iterations = io::numberOr<int>(l, "iterations", o.lattice.mcmc.iterations, w);
    o.lattice.mcmc.burn_in = io::numberOr<int>(l, "burn_in", o.lattice.mcmc.burn_in, w);
    o.lattice.mcmc.seed = io::numberOr<std::uint64_t>(l, "seed", o.lattice.mcmc.seed, w);
    o.lattice.model.gamma = io::numberOr<double>(l, "gamma", o.lattice.model.gamma, w);
    o.lattice.model.gamma_points = io::numberOr<double>(l, "gamma_points", o.lattice.model.gamma_points, w);
    o.lattice.model.beta = io::numberOr<double>(l, "beta", o.lattice.model.beta, w);
    o.lattice.min_lattice_nodes = io::numberOr<int>(l, "min_lattice_nodes", o.lattice.min_lattice_nodes, w);
  }
  if (g.is_object()) {
    const std::string w = where + ".grammar";
    o.grammar.partitions = io::numberOr<int>(g, "partitions", o.grammar.partitions, w);
    o.grammar.iterations = io::numberOr<int>(g, "iterations", o.grammar.iterations, w);
    o.grammar.burn_in = io::numberOr<int>(g, "burn_in", o.grammar.burn_in, w);
    o.grammar.seed = io::numberOr<std::uint64_t>(g, "seed", o.grammar.seed, w);
  }
  try {
    o.Check();
  } catch (const fl::Error& e) {
    throw InputError(where, e.what());
  }
  return o;
}

// --- FacadeDocument ------------------------------------------------------------------------

FacadeDocument::FacadeDocument(QObject* parent)
    : ImageDocument(QStringLiteral("facade"), parent), options_(defaultFacadeOptions()) {
  // A new input image (or File ▸ New) starts from no lattice and no parse.
  connect(this, &Document::contentReset, this, [this]() {
    if (!lattice_.base_tokens.empty() || !lattice_.nodes.empty()) setLattice({});
    if (!grammar_.empty()) setGrammar({});
    setSemantics({});
    selectedNode_ = -1;
  });
}

void FacadeDocument::setLattice(lattice::EditableLattice lattice) {
  lattice_ = std::move(lattice);
  if (selectedNode_ >= lattice_.nodeCount()) selectedNode_ = -1;
  Q_EMIT latticeChanged();
}

void FacadeDocument::setGrammar(grammar::EditableParse grammar) {
  grammar_ = std::move(grammar);
  Q_EMIT grammarChanged();
}

void FacadeDocument::setOptions(FacadeOptions options) {
  options_ = std::move(options);
  Q_EMIT optionsChanged();
}

void FacadeDocument::setSemantics(FacadeSemantics semantics) {
  semantics_ = std::move(semantics);
  if (semantics_.clean.empty()) showClean_ = false;
  Q_EMIT semanticsChanged();
}

void FacadeDocument::setLiveSolve(std::optional<LiveSolve> live) {
  live_ = std::move(live);
  Q_EMIT liveSolveChanged();
}

void FacadeDocument::setShowWall(bool show) {
  if (changeField(showWall_, show)) Q_EMIT viewStateChanged();
}

void FacadeDocument::setShowBricks(bool show) {
  if (changeField(showBricks_, show)) Q_EMIT viewStateChanged();
}

void FacadeDocument::setShowClean(bool show, double swipe) {
  show = show && !semantics_.clean.empty();
  swipe = std::clamp(swipe, 0.0, 1.0);
  if (showClean_ == show && swipe_ == swipe) return;
  showClean_ = show;
  swipe_ = swipe;
  Q_EMIT viewStateChanged();
}

void FacadeDocument::setShowTokens(bool show) {
  if (changeField(showTokens_, show)) Q_EMIT viewStateChanged();
}

void FacadeDocument::setSelectedNode(int node) {
  if (changeField(selectedNode_, node)) Q_EMIT viewStateChanged();
}

QImage FacadeDocument::imagePixels() const {
  const Layer* l = layer(QStringLiteral("image"));
  return l ? l->image : QImage();
}

cv::Mat FacadeDocument::toMat(const QImage& image) {
  if (image.isNull()) return {};
  const QImage rgb = image.convertToFormat(QImage::Format_BGR888);
  cv::Mat out(rgb.height(), rgb.width(), CV_8UC3);
  for (int y = 0; y < rgb.height(); ++y)
    std::copy_n(rgb.constScanLine(y), static_cast<std::size_t>(rgb.width()) * 3, out.ptr<uchar>(y));
  return out;
}

void FacadeDocument::writeTo(fl::io::Project& project) const {
  project.facade_image = path_;
  project.options["lattice"] = options_.latticeJson();
  project.options["grammar"] = options_.grammarJson();
  // Keys of corrections.facade this version does not write are kept; a section that could not be
  // restored is left as it was in the file (nothing the user saved is lost).
  if (!restoreProblem_.isEmpty() && lattice_.empty() && grammar_.empty()) return;
  nlohmann::json c = project.corrections.contains("facade") && project.corrections["facade"].is_object()
                         ? project.corrections["facade"]
                         : nlohmann::json::object();
  c.erase("lattice");
  c.erase("grammar");
  c.erase("semantics");
  if (!lattice_.base_tokens.empty() || !lattice_.constraints.added_nodes.empty()) c["lattice"] = lattice_.toJson();
  if (!grammar_.empty()) c["grammar"] = grammar_.toJson();
  const nlohmann::json sem = semantics_.toJson();
  if (sem.size() > 1 || semantics_.scrub_method != "ppca" || semantics_.scrub_bases != 8 || !semantics_.clean.empty())
    c["semantics"] = sem;
  if (c.empty())
    project.corrections.erase("facade");
  else
    project.corrections["facade"] = c;
}

void FacadeDocument::readFrom(const fl::io::Project& project) {
  setImage(project.facade_image, {});
  restoreProblem_.clear();
  // A damaged facade section is reported and skipped; the rest of the project still opens.
  try {
    setOptions(FacadeOptions::fromJson(project.options.value("lattice", nlohmann::json()),
                                       project.options.value("grammar", nlohmann::json()), "options"));
  } catch (const fl::Error& e) {
    restoreProblem_ = QString::fromStdString(e.what());
    setOptions({});
  }
  if (!project.corrections.contains("facade")) return;
  const nlohmann::json& f = project.corrections["facade"];
  try {
    if (f.contains("lattice")) setLattice(lattice::EditableLattice::fromJson(f["lattice"], "corrections.facade.lattice"));
    if (f.contains("grammar")) setGrammar(grammar::EditableParse::fromJson(f["grammar"], "corrections.facade.grammar"));
    if (f.contains("semantics"))
      setSemantics(FacadeSemantics::fromJson(f["semantics"], "corrections.facade.semantics", lattice_.image_size));
  } catch (const fl::Error& e) {
    restoreProblem_ = QString::fromStdString(e.what());
  }
}

void FacadeDocument::clear() {
  setImage({}, {});
  setOptions(defaultFacadeOptions());
}

}  // namespace fl::ui
