#include "engine/grammar/edits.h"

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"
#include "engine/io/json_values.h"

namespace fl::grammar {

// --- EditableParse -------------------------------------------------------------------------

const RuleSpread* EditableParse::spread(const std::string& path) const {
  for (const auto& s : spreads)
    if (s.region == path) return &s;
  return nullptr;
}

bool EditableParse::isFixed(const std::string& path) const {
  return std::any_of(constraints.fixed.begin(), constraints.fixed.end(),
                     [&](const Production& p) { return p.region == path; });
}

bool EditableParse::isNoSplitLeaf(const std::string& path) const {
  return std::find(constraints.leaves.begin(), constraints.leaves.end(), path) != constraints.leaves.end();
}

EditableParse EditableParse::fromResult(const ParseResult& r, std::vector<Quad> quads,
                                        ParseConstraints constraints, int partitions) {
  EditableParse g;
  g.quads = std::move(quads);
  g.tree = r.tree;
  g.spreads = r.spreads;
  g.constraints = std::move(constraints);
  g.window_size = r.window_size;
  g.log_likelihood = r.log_likelihood;
  g.partitions = partitions;
  g.iterations = r.iterations;
  g.accepted = r.accepted;
  return g;
}

nlohmann::json EditableParse::exportJson() const {
  ParseResult r;
  r.tree = tree;
  r.derivation = derivationOf(tree);
  // Spreads follow the derivation's order.
  for (const auto& p : r.derivation) {
    const RuleSpread* s = spread(p.region);
    r.spreads.push_back(s ? *s : RuleSpread{p.region, 0.0, 0.0, 0.0});
  }
  r.log_likelihood = log_likelihood;
  r.iterations = iterations;
  r.accepted = accepted;
  r.window_size = window_size;
  nlohmann::json j = grammar::toJson(r, quads);  // the engine's grammar.json
  j["constraints"] = constraints.toJson();
  return j;
}

nlohmann::json EditableParse::toJson() const {
  nlohmann::json j;
  j["windows"] = nlohmann::json::array();
  for (const auto& q : quads) j["windows"].push_back(io::quadToJson(q));
  j["tree"] = tree.toJson();
  j["spreads"] = nlohmann::json::array();
  for (const auto& s : spreads)
    j["spreads"].push_back({{"region", s.region}, {"ratio_sd", s.ratio_sd}, {"thickness_sd", s.thickness_sd},
                            {"support", s.support}});
  j["constraints"] = constraints.toJson();
  j["window_size"] = {window_size.width, window_size.height};
  j["log_likelihood"] = log_likelihood;
  j["partitions"] = partitions;
  j["mcmc"] = {{"iterations", iterations}, {"accepted", accepted}};
  return j;
}

EditableParse EditableParse::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where, "must be an object");
  EditableParse g;
  if (j.contains("windows")) {
    if (!j["windows"].is_array()) throw InputError(where + ".windows", "must be an array");
    for (std::size_t i = 0; i < j["windows"].size(); ++i)
      g.quads.push_back(io::quadFromJson(j["windows"][i], where + ".windows[" + std::to_string(i) + "]"));
  }
  if (j.contains("tree")) g.tree = ParseNode::fromJson(j["tree"], where + ".tree");
  if (j.contains("spreads") && j["spreads"].is_array())
    for (const auto& s : j["spreads"]) {
      if (!s.is_object()) continue;
      g.spreads.push_back({s.value("region", std::string("0")), io::numberOr<double>(s, "ratio_sd", 0.0, where),
                           io::numberOr<double>(s, "thickness_sd", 0.0, where),
                           io::numberOr<double>(s, "support", 0.0, where)});
    }
  if (j.contains("constraints")) g.constraints = ParseConstraints::fromJson(j["constraints"], where + ".constraints");
  if (j.contains("window_size") && j["window_size"].is_array() && j["window_size"].size() == 2 &&
      j["window_size"][0].is_number_integer() && j["window_size"][1].is_number_integer())
    g.window_size = {j["window_size"][0].get<int>(), j["window_size"][1].get<int>()};
  g.log_likelihood = io::numberOr<double>(j, "log_likelihood", 0.0, where);
  g.partitions = io::numberOr<int>(j, "partitions", g.tree.leafCount(), where);
  if (j.contains("mcmc")) {
    g.iterations = io::numberOr<int>(j["mcmc"], "iterations", 0, where + ".mcmc");
    g.accepted = io::numberOr<int>(j["mcmc"], "accepted", 0, where + ".mcmc");
  }
  return g;
}

namespace {
void walk(const ParseNode& n, const cv::Rect2d& r, std::vector<SplitGeometry>& splits,
          std::vector<LeafGeometry>& leaves) {
  if (n.leaf || n.children.size() != 2) {
    leaves.push_back({n.path, r});
    return;
  }
  cv::Rect2d a, b;
  splitRegion(r, n.op, n.ratio, n.thickness, a, b);
  cv::Rect2d bar = n.op == SplitOp::VSplit
                       ? cv::Rect2d(r.x, a.y + a.height, r.width, std::max(0.0, b.y - a.y - a.height))
                       : cv::Rect2d(a.x + a.width, r.y, std::max(0.0, b.x - a.x - a.width), r.height);
  splits.push_back({n.path, n.op, r, bar, n.ratio, n.thickness});
  walk(n.children[0], a, splits, leaves);
  walk(n.children[1], b, splits, leaves);
}

ParseNode* findMutable(ParseNode& n, const std::string& path) {
  if (n.path == path) return &n;
  for (auto& c : n.children)
    if (path.rfind(c.path, 0) == 0)
      if (ParseNode* f = findMutable(c, path)) return f;
  return nullptr;
}

void setFixed(EditableParse& g, const ParseNode& n) {
  Production p;
  p.region = n.path;
  p.op = n.op;
  p.ratio = n.ratio;
  p.thickness = n.thickness;
  auto& f = g.constraints.fixed;
  auto it = std::find_if(f.begin(), f.end(), [&](const Production& q) { return q.region == n.path; });
  if (it != f.end())
    *it = p;
  else
    f.push_back(p);
}
// Locks split `path` and the splits it lies in (a fixed child is only meaningful inside its
// parent's fixed geometry) as fixed productions at their current values.
void lockChain(EditableParse& g, std::string p) {
  while (true) {
    if (const ParseNode* a = findMutable(g.tree, p); a && !a->leaf) setFixed(g, *a);
    const auto slash = p.rfind('/');
    if (slash == std::string::npos) break;
    p = p.substr(0, slash);
  }
}
}  // namespace

void treeGeometry(const ParseNode& tree, std::vector<SplitGeometry>& splits, std::vector<LeafGeometry>& leaves) {
  splits.clear();
  leaves.clear();
  walk(tree, cv::Rect2d(0, 0, 1, 1), splits, leaves);
}

const ParseNode* findNode(const ParseNode& tree, const std::string& path) {
  return findMutable(const_cast<ParseNode&>(tree), path);
}

EditableParse withSplitMoved(EditableParse g, const std::string& path, double ratio) {
  ParseNode* n = findMutable(g.tree, path);
  if (!n || n->leaf) return g;
  // Keep both panes non-empty: the bar stays inside the region.
  const double lo = n->thickness + 0.01, hi = 1.0 - n->thickness - 0.01;
  n->ratio = std::clamp(ratio, std::min(lo, 0.5), std::max(hi, 0.5));
  lockChain(g, path);
  return g;
}

EditableParse withSplitThickness(EditableParse g, const std::string& path, double thickness) {
  ParseNode* n = findMutable(g.tree, path);
  if (!n || n->leaf) return g;
  // The bar stays inside the region with both panes non-empty.
  const double room = std::max(0.0, std::min(n->ratio, 1.0 - n->ratio) - 0.01);
  n->thickness = std::clamp(thickness, 0.0, room);
  lockChain(g, path);
  return g;
}

EditableParse withLeafLockToggled(EditableParse g, const std::string& path) {
  auto& l = g.constraints.leaves;
  auto it = std::find(l.begin(), l.end(), path);
  if (it != l.end()) {
    l.erase(it);
  } else {
    // A leaf cannot be both a fixed split and a no-split leaf.
    auto& f = g.constraints.fixed;
    f.erase(std::remove_if(f.begin(), f.end(), [&](const Production& q) { return q.region == path; }), f.end());
    l.push_back(path);
  }
  return g;
}

EditableParse withSplitUnlocked(EditableParse g, const std::string& path) {
  auto& f = g.constraints.fixed;
  f.erase(std::remove_if(f.begin(), f.end(), [&](const Production& q) { return q.region == path; }), f.end());
  return g;
}

EditableParse withSplitAdded(EditableParse g, const std::string& path, SplitOp op, double ratio) {
  ParseNode* n = findMutable(g.tree, path);
  if (!n || !n->leaf) return g;
  std::vector<SplitGeometry> splits;
  std::vector<LeafGeometry> leaves;
  treeGeometry(g.tree, splits, leaves);
  std::vector<double> th;
  for (const auto& sp : splits) th.push_back(sp.thickness);
  double thickness = 0.01;
  if (!th.empty()) {
    std::nth_element(th.begin(), th.begin() + static_cast<std::ptrdiff_t>(th.size() / 2), th.end());
    thickness = th[th.size() / 2];
  }
  thickness = std::clamp(thickness, 0.0, 0.2);
  n->leaf = false;
  n->op = op;
  n->ratio = std::clamp(ratio, thickness + 0.05, 1.0 - thickness - 0.05);
  n->thickness = thickness;
  n->children.assign(2, ParseNode());
  n->children[0].path = path + "/0";
  n->children[1].path = path + "/1";
  // A pane that was locked "no split" is split now by the user's choice.
  auto& l = g.constraints.leaves;
  l.erase(std::remove(l.begin(), l.end(), path), l.end());
  lockChain(g, path);
  g.partitions = g.tree.leafCount();
  return g;
}

EditableParse withSplitRemoved(EditableParse g, const std::string& path) {
  ParseNode* n = findMutable(g.tree, path);
  if (!n || n->leaf) return g;
  const int after = g.tree.leafCount() - n->leafCount() + 1;
  if (after < 2) return g;
  n->leaf = true;
  n->children.clear();
  // Locks of the removed split and of everything below it go (a region "path/..." no longer
  // exists); the splits above it stay as they were.
  const auto below = [&](const std::string& q) { return q == path || q.rfind(path + "/", 0) == 0; };
  auto& f = g.constraints.fixed;
  f.erase(std::remove_if(f.begin(), f.end(), [&](const Production& q) { return below(q.region); }), f.end());
  auto& l = g.constraints.leaves;
  l.erase(std::remove_if(l.begin(), l.end(), below), l.end());
  g.spreads.erase(std::remove_if(g.spreads.begin(), g.spreads.end(),
                                 [&](const RuleSpread& s) { return below(s.region); }),
                  g.spreads.end());
  g.partitions = g.tree.leafCount();
  return g;
}
}  // namespace fl::grammar
