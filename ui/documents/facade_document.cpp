#include "ui/documents/facade_document.h"

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"
#include "engine/io/project.h"

namespace fl::ui {


namespace {

nlohmann::json quadJson(const Quad& q) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : q) a.push_back({p.x, p.y});
  return a;
}

Quad quadFrom(const nlohmann::json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 4) throw InputError(where, "needs 4 corners [[x,y] TL, BL, BR, TR]");
  Quad q;
  for (std::size_t c = 0; c < 4; ++c) {
    const auto& p = j[c];
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
      throw InputError(where, "corners must be [x, y] numbers");
    q[c] = {p[0].get<double>(), p[1].get<double>()};
    if (!std::isfinite(q[c].x) || !std::isfinite(q[c].y)) throw InputError(where, "corners must be finite");
  }
  return q;
}

nlohmann::json edgeJson(const lattice::EdgeRef& e) {
  return {{"from", e.from}, {"to", e.to}, {"dir", e.dir == lattice::Dir::Right ? "right" : "up"}};
}

lattice::EdgeRef edgeFrom(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object() || !j.contains("from") || !j.contains("to") || !j["from"].is_number_integer() ||
      !j["to"].is_number_integer())
    throw InputError(where, "an edge needs integer \"from\" and \"to\"");
  lattice::EdgeRef e;
  e.from = j["from"].get<int>();
  e.to = j["to"].get<int>();
  const std::string d = j.value("dir", std::string("right"));
  if (d != "right" && d != "up") throw InputError(where + ".dir", "must be \"right\" or \"up\"");
  e.dir = d == "right" ? lattice::Dir::Right : lattice::Dir::Up;
  return e;
}

template <class T>
T numberAt(const nlohmann::json& j, const char* key, T def, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) return def;
  if (!j[key].is_number()) throw InputError(where + "." + key, "must be a number");
  return j[key].get<T>();
}

bool contains(const std::vector<lattice::EdgeRef>& v, const lattice::EdgeRef& e) {
  return std::find(v.begin(), v.end(), e) != v.end();
}

void erase(std::vector<lattice::EdgeRef>& v, const lattice::EdgeRef& e) {
  v.erase(std::remove(v.begin(), v.end(), e), v.end());
}

}  // namespace

// --- FacadeLattice -------------------------------------------------------------------------

bool FacadeLattice::isDeleted(int node) const {
  const auto& d = constraints.deleted_nodes;
  return std::find(d.begin(), d.end(), node) != d.end();
}

bool FacadeLattice::isEdited(int node) const {
  return std::any_of(constraints.edited_quads.begin(), constraints.edited_quads.end(),
                     [node](const auto& e) { return e.first == node; });
}

bool FacadeLattice::isPinned(const lattice::EdgeRef& e) const { return contains(constraints.pinned, e); }
bool FacadeLattice::isForbidden(const lattice::EdgeRef& e) const { return contains(constraints.forbidden, e); }
bool FacadeLattice::hasEdge(const lattice::EdgeRef& e) const { return contains(edges, e); }

std::vector<int> FacadeLattice::componentOf() const {
  std::vector<int> c(nodes.size(), -1);
  for (std::size_t li = 0; li < lattices.size(); ++li)
    for (int v : lattices[li].nodes)
      if (v >= 0 && v < static_cast<int>(c.size())) c[static_cast<std::size_t>(v)] = static_cast<int>(li);
  return c;
}

FacadeLattice::Structure FacadeLattice::structure() const {
  Structure st;
  st.graph.tokens = nodes;
  st.graph.kind = kind;
  const int n = static_cast<int>(nodes.size());
  st.state = lattice::LatticeState(n);
  for (const auto& e : edges)
    if (e.from >= 0 && e.from < n && e.to >= 0 && e.to < n) st.state.setEdge(e.from, e.to, e.dir, 0.0);
  return st;
}

void FacadeLattice::refresh() {
  // The engine's own rule (solveLattice): added nodes appended, edited quads replaced.
  nodes = base_tokens;
  for (const auto& q : constraints.added_nodes) nodes.push_back(lattice::tokenFromCorners(q, 1.0));
  for (const auto& [id, q] : constraints.edited_quads) {
    if (id < 0 || id >= static_cast<int>(nodes.size())) continue;
    const lattice::Token old = nodes[static_cast<std::size_t>(id)];
    lattice::Token t = lattice::tokenFromCorners(q, old.score);
    t.alignment = old.alignment;
    nodes[static_cast<std::size_t>(id)] = t;
  }
  // Lattices and windows of the current configuration (only the tokens are needed).
  const auto [g, s] = structure();
  const int n = static_cast<int>(nodes.size());
  lattices = n > 0 ? lattice::extractLattices(g, s, min_lattice_nodes) : std::vector<lattice::Lattice>{};
  if (lattices.empty()) {
    selected = 0;
    windows.clear();
  } else {
    selected = std::clamp(selected, 0, static_cast<int>(lattices.size()) - 1);
    windows = lattice::latticeWindows(g, s, lattices[static_cast<std::size_t>(selected)]);
  }
}

FacadeLattice FacadeLattice::fromResult(const lattice::LatticeResult& r, std::vector<lattice::Token> tokens,
                                        lattice::LatticeConstraints constraints, int minLatticeNodes) {
  FacadeLattice l;
  l.image_size = r.image_size;
  l.kind = r.graph.kind;
  l.base_tokens = std::move(tokens);
  constraints.initial_edges.clear();
  l.constraints = std::move(constraints);
  l.edges = r.edges;
  l.min_lattice_nodes = minLatticeNodes;
  l.iterations = r.mcmc.iterations;
  l.accepted = r.mcmc.accepted;
  l.best_log_posterior = r.mcmc.best_log_posterior;
  l.trace = r.mcmc.trace;
  l.timings_ms = r.timings_ms;
  l.message = r.message;
  l.graph = std::make_shared<const lattice::LatticeGraph>(r.graph);
  l.refresh();
  return l;
}

nlohmann::json FacadeLattice::exportJson() const {
  lattice::LatticeResult r;
  r.image_size = image_size;
  r.tokens = static_cast<int>(base_tokens.size());
  r.graph.tokens = nodes;
  r.graph.kind = kind;
  r.edges = edges;
  r.lattices = lattices;
  r.windows = windows;
  r.mcmc.iterations = iterations;
  r.mcmc.accepted = accepted;
  r.mcmc.best_log_posterior = best_log_posterior;
  r.mcmc.trace = trace;
  r.timings_ms = timings_ms;
  r.message = message;
  nlohmann::json j = lattice::toJson(r);
  j["constraints"] = constraints.toJson();
  j["selected_lattice"] = selected;
  return j;
}

nlohmann::json FacadeLattice::toJson() const {
  nlohmann::json j;
  j["image"] = {{"width", image_size.width}, {"height", image_size.height}};
  j["kind"] = kind == lattice::TokenKind::Quad ? "quad" : "point";
  j["tokens"] = nlohmann::json::array();
  for (const auto& t : base_tokens)
    j["tokens"].push_back({{"quad", quadJson(t.quad)}, {"score", t.score}, {"alignment", t.alignment}});
  j["constraints"] = constraints.toJson();
  j["edges"] = nlohmann::json::array();
  for (const auto& e : edges) j["edges"].push_back(edgeJson(e));
  j["min_lattice_nodes"] = min_lattice_nodes;
  j["selected_lattice"] = selected;
  j["mcmc"] = {{"iterations", iterations}, {"accepted", accepted}, {"best_log_posterior", best_log_posterior},
               {"trace", trace}};
  j["timings_ms"] = {{"rectify", timings_ms.rectify}, {"tokens", timings_ms.tokens},
                     {"graph", timings_ms.graph}, {"mcmc", timings_ms.mcmc}};
  if (!message.empty()) j["message"] = message;
  return j;
}

FacadeLattice FacadeLattice::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where, "must be an object");
  FacadeLattice l;
  if (j.contains("image")) {
    l.image_size.width = numberAt<int>(j["image"], "width", 0, where + ".image");
    l.image_size.height = numberAt<int>(j["image"], "height", 0, where + ".image");
  }
  l.kind = j.value("kind", std::string("quad")) == "point" ? lattice::TokenKind::Point : lattice::TokenKind::Quad;
  if (j.contains("tokens")) {
    if (!j["tokens"].is_array()) throw InputError(where + ".tokens", "must be an array");
    for (std::size_t i = 0; i < j["tokens"].size(); ++i) {
      const auto& t = j["tokens"][i];
      const std::string w = where + ".tokens[" + std::to_string(i) + "]";
      if (!t.is_object() || !t.contains("quad")) throw InputError(w, "needs a \"quad\"");
      const Quad q = quadFrom(t["quad"], w + ".quad");
      lattice::Token tok = lattice::tokenFromCorners(q, numberAt<double>(t, "score", 1.0, w));
      tok.quad = q;  // stored in the tokenizer's own order
      tok.alignment = numberAt<double>(t, "alignment", 1.0, w);
      l.base_tokens.push_back(tok);
    }
  }
  if (j.contains("constraints")) l.constraints = lattice::LatticeConstraints::fromJson(j["constraints"], where + ".constraints");
  l.constraints.initial_edges.clear();
  const int n = static_cast<int>(l.base_tokens.size() + l.constraints.added_nodes.size());
  auto checkEdge = [&](const lattice::EdgeRef& e, const std::string& w) {
    if (e.from < 0 || e.from >= n || e.to < 0 || e.to >= n || e.from == e.to)
      throw InputError(w, "names a node that does not exist (" + std::to_string(n) + " nodes)");
  };
  for (const auto& e : l.constraints.pinned) checkEdge(e, where + ".constraints.pinned");
  for (const auto& e : l.constraints.forbidden) checkEdge(e, where + ".constraints.forbidden");
  for (int v : l.constraints.deleted_nodes)
    if (v < 0 || v >= n) throw InputError(where + ".constraints.deleted_nodes", "names a node that does not exist");
  for (const auto& [v, q] : l.constraints.edited_quads)
    if (v < 0 || v >= n) throw InputError(where + ".constraints.edited_quads", "names a node that does not exist");
  if (j.contains("edges")) {
    if (!j["edges"].is_array()) throw InputError(where + ".edges", "must be an array");
    for (std::size_t i = 0; i < j["edges"].size(); ++i) {
      const std::string w = where + ".edges[" + std::to_string(i) + "]";
      const lattice::EdgeRef e = edgeFrom(j["edges"][i], w);
      checkEdge(e, w);
      l.edges.push_back(e);
    }
  }
  l.min_lattice_nodes = std::max(2, numberAt<int>(j, "min_lattice_nodes", 5, where));
  l.selected = std::max(0, numberAt<int>(j, "selected_lattice", 0, where));
  if (j.contains("mcmc")) {
    const auto& m = j["mcmc"];
    l.iterations = numberAt<int>(m, "iterations", 0, where + ".mcmc");
    l.accepted = numberAt<int>(m, "accepted", 0, where + ".mcmc");
    l.best_log_posterior = numberAt<double>(m, "best_log_posterior", 0.0, where + ".mcmc");
    if (m.contains("trace") && m["trace"].is_array())
      for (const auto& v : m["trace"])
        if (v.is_number()) l.trace.push_back(v.get<double>());
  }
  if (j.contains("timings_ms")) {
    const auto& t = j["timings_ms"];
    l.timings_ms.rectify = numberAt<double>(t, "rectify", 0.0, where + ".timings_ms");
    l.timings_ms.tokens = numberAt<double>(t, "tokens", 0.0, where + ".timings_ms");
    l.timings_ms.graph = numberAt<double>(t, "graph", 0.0, where + ".timings_ms");
    l.timings_ms.mcmc = numberAt<double>(t, "mcmc", 0.0, where + ".timings_ms");
  }
  l.message = j.value("message", std::string());
  l.refresh();
  return l;
}

lattice::EdgeRef edgeBetween(const FacadeLattice& l, int a, int b) {
  const cv::Point2d d = l.nodes[static_cast<std::size_t>(b)].center - l.nodes[static_cast<std::size_t>(a)].center;
  lattice::EdgeRef e;
  if (std::abs(d.x) >= std::abs(d.y)) {  // horizontal: from the left node to the right one
    e.dir = lattice::Dir::Right;
    e.from = d.x >= 0 ? a : b;
    e.to = d.x >= 0 ? b : a;
  } else {  // vertical: "up" goes from the lower node to the one above (image y down)
    e.dir = lattice::Dir::Up;
    e.from = d.y <= 0 ? a : b;
    e.to = d.y <= 0 ? b : a;
  }
  return e;
}

FacadeLattice withCornerMoved(FacadeLattice l, int node, int corner, const cv::Point2d& pos) {
  if (node < 0 || node >= l.nodeCount() || corner < 0 || corner > 3) return l;
  Quad q = l.nodes[static_cast<std::size_t>(node)].quad;
  q[static_cast<std::size_t>(corner)] = pos;
  if (l.isAdded(node)) {
    l.constraints.added_nodes[static_cast<std::size_t>(node) - l.base_tokens.size()] = q;
  } else {
    auto& eq = l.constraints.edited_quads;
    auto it = std::find_if(eq.begin(), eq.end(), [node](const auto& e) { return e.first == node; });
    if (it != eq.end())
      it->second = q;
    else
      eq.emplace_back(node, q);
  }
  l.refresh();
  return l;
}

FacadeLattice withEdgeAdded(FacadeLattice l, int a, int b) {
  if (a == b || a < 0 || b < 0 || a >= l.nodeCount() || b >= l.nodeCount()) return l;
  const lattice::EdgeRef e = edgeBetween(l, a, b);
  // A node has one link per direction: the new edge replaces from's old d-link and to's old
  // reverse link (as LatticeState::setEdge), and unpins them.
  auto clash = [&](const lattice::EdgeRef& o) {
    return o.dir == e.dir && (o.from == e.from || o.to == e.to) && !(o == e);
  };
  for (const auto& o : std::vector<lattice::EdgeRef>(l.edges))
    if (clash(o)) erase(l.edges, o);
  for (const auto& o : std::vector<lattice::EdgeRef>(l.constraints.pinned))
    if (clash(o)) erase(l.constraints.pinned, o);
  erase(l.constraints.forbidden, e);
  auto& del = l.constraints.deleted_nodes;
  del.erase(std::remove_if(del.begin(), del.end(), [&](int v) { return v == e.from || v == e.to; }), del.end());
  if (!contains(l.constraints.pinned, e)) l.constraints.pinned.push_back(e);
  if (!contains(l.edges, e)) l.edges.push_back(e);
  l.refresh();
  return l;
}

FacadeLattice withEdgeRemoved(FacadeLattice l, const lattice::EdgeRef& e) {
  erase(l.edges, e);
  erase(l.constraints.pinned, e);
  if (!contains(l.constraints.forbidden, e)) l.constraints.forbidden.push_back(e);
  l.refresh();
  return l;
}

FacadeLattice withNodeAdded(FacadeLattice l, const Quad& quad) {
  l.constraints.added_nodes.push_back(quad);
  l.refresh();
  return l;
}

FacadeLattice withNodeDeleted(FacadeLattice l, int node) {
  if (node < 0 || node >= l.nodeCount() || l.isDeleted(node)) return l;
  auto touches = [node](const lattice::EdgeRef& e) { return e.from == node || e.to == node; };
  l.edges.erase(std::remove_if(l.edges.begin(), l.edges.end(), touches), l.edges.end());
  auto& p = l.constraints.pinned;
  p.erase(std::remove_if(p.begin(), p.end(), touches), p.end());
  l.constraints.deleted_nodes.push_back(node);
  l.refresh();
  return l;
}

// --- FacadeGrammar -------------------------------------------------------------------------

const grammar::RuleSpread* FacadeGrammar::spread(const std::string& path) const {
  for (const auto& s : spreads)
    if (s.region == path) return &s;
  return nullptr;
}

bool FacadeGrammar::isFixed(const std::string& path) const {
  return std::any_of(constraints.fixed.begin(), constraints.fixed.end(),
                     [&](const grammar::Production& p) { return p.region == path; });
}

bool FacadeGrammar::isNoSplitLeaf(const std::string& path) const {
  return std::find(constraints.leaves.begin(), constraints.leaves.end(), path) != constraints.leaves.end();
}

FacadeGrammar FacadeGrammar::fromResult(const grammar::ParseResult& r, std::vector<Quad> quads,
                                        grammar::ParseConstraints constraints, int partitions) {
  FacadeGrammar g;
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

nlohmann::json FacadeGrammar::exportJson() const {
  grammar::ParseResult r;
  r.tree = tree;
  r.derivation = grammar::derivationOf(tree);
  // Spreads follow the derivation's order.
  for (const auto& p : r.derivation) {
    const grammar::RuleSpread* s = spread(p.region);
    r.spreads.push_back(s ? *s : grammar::RuleSpread{p.region, 0.0, 0.0, 0.0});
  }
  r.log_likelihood = log_likelihood;
  r.iterations = iterations;
  r.accepted = accepted;
  r.window_size = window_size;
  nlohmann::json j = grammar::toJson(r, quads);
  j["constraints"] = constraints.toJson();
  return j;
}

nlohmann::json FacadeGrammar::toJson() const {
  nlohmann::json j;
  j["windows"] = nlohmann::json::array();
  for (const auto& q : quads) j["windows"].push_back(quadJson(q));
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

FacadeGrammar FacadeGrammar::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where, "must be an object");
  FacadeGrammar g;
  if (j.contains("windows")) {
    if (!j["windows"].is_array()) throw InputError(where + ".windows", "must be an array");
    for (std::size_t i = 0; i < j["windows"].size(); ++i)
      g.quads.push_back(quadFrom(j["windows"][i], where + ".windows[" + std::to_string(i) + "]"));
  }
  if (j.contains("tree")) g.tree = grammar::ParseNode::fromJson(j["tree"], where + ".tree");
  if (j.contains("spreads") && j["spreads"].is_array())
    for (const auto& s : j["spreads"]) {
      if (!s.is_object()) continue;
      g.spreads.push_back({s.value("region", std::string("0")), numberAt<double>(s, "ratio_sd", 0.0, where),
                           numberAt<double>(s, "thickness_sd", 0.0, where),
                           numberAt<double>(s, "support", 0.0, where)});
    }
  if (j.contains("constraints")) g.constraints = grammar::ParseConstraints::fromJson(j["constraints"], where + ".constraints");
  if (j.contains("window_size") && j["window_size"].is_array() && j["window_size"].size() == 2 &&
      j["window_size"][0].is_number_integer() && j["window_size"][1].is_number_integer())
    g.window_size = {j["window_size"][0].get<int>(), j["window_size"][1].get<int>()};
  g.log_likelihood = numberAt<double>(j, "log_likelihood", 0.0, where);
  g.partitions = numberAt<int>(j, "partitions", g.tree.leafCount(), where);
  if (j.contains("mcmc")) {
    g.iterations = numberAt<int>(j["mcmc"], "iterations", 0, where + ".mcmc");
    g.accepted = numberAt<int>(j["mcmc"], "accepted", 0, where + ".mcmc");
  }
  return g;
}

namespace {
void walk(const grammar::ParseNode& n, const cv::Rect2d& r, std::vector<SplitGeometry>& splits,
          std::vector<LeafGeometry>& leaves) {
  if (n.leaf || n.children.size() != 2) {
    leaves.push_back({n.path, r});
    return;
  }
  cv::Rect2d a, b;
  grammar::splitRegion(r, n.op, n.ratio, n.thickness, a, b);
  cv::Rect2d bar = n.op == grammar::SplitOp::VSplit
                       ? cv::Rect2d(r.x, a.y + a.height, r.width, std::max(0.0, b.y - a.y - a.height))
                       : cv::Rect2d(a.x + a.width, r.y, std::max(0.0, b.x - a.x - a.width), r.height);
  splits.push_back({n.path, n.op, r, bar, n.ratio, n.thickness});
  walk(n.children[0], a, splits, leaves);
  walk(n.children[1], b, splits, leaves);
}

grammar::ParseNode* findMutable(grammar::ParseNode& n, const std::string& path) {
  if (n.path == path) return &n;
  for (auto& c : n.children)
    if (path.rfind(c.path, 0) == 0)
      if (grammar::ParseNode* f = findMutable(c, path)) return f;
  return nullptr;
}

void setFixed(FacadeGrammar& g, const grammar::ParseNode& n) {
  grammar::Production p;
  p.region = n.path;
  p.op = n.op;
  p.ratio = n.ratio;
  p.thickness = n.thickness;
  auto& f = g.constraints.fixed;
  auto it = std::find_if(f.begin(), f.end(), [&](const grammar::Production& q) { return q.region == n.path; });
  if (it != f.end())
    *it = p;
  else
    f.push_back(p);
}
// Locks split `path` and the splits it lies in (a fixed child is only meaningful inside its
// parent's fixed geometry) as fixed productions at their current values.
void lockChain(FacadeGrammar& g, std::string p) {
  while (true) {
    if (const grammar::ParseNode* a = findMutable(g.tree, p); a && !a->leaf) setFixed(g, *a);
    const auto slash = p.rfind('/');
    if (slash == std::string::npos) break;
    p = p.substr(0, slash);
  }
}
}  // namespace

void treeGeometry(const grammar::ParseNode& tree, std::vector<SplitGeometry>& splits, std::vector<LeafGeometry>& leaves) {
  splits.clear();
  leaves.clear();
  walk(tree, cv::Rect2d(0, 0, 1, 1), splits, leaves);
}

const grammar::ParseNode* findNode(const grammar::ParseNode& tree, const std::string& path) {
  return findMutable(const_cast<grammar::ParseNode&>(tree), path);
}

FacadeGrammar withSplitMoved(FacadeGrammar g, const std::string& path, double ratio) {
  grammar::ParseNode* n = findMutable(g.tree, path);
  if (!n || n->leaf) return g;
  // Keep both panes non-empty: the bar stays inside the region.
  const double lo = n->thickness + 0.01, hi = 1.0 - n->thickness - 0.01;
  n->ratio = std::clamp(ratio, std::min(lo, 0.5), std::max(hi, 0.5));
  lockChain(g, path);
  return g;
}

FacadeGrammar withSplitThickness(FacadeGrammar g, const std::string& path, double thickness) {
  grammar::ParseNode* n = findMutable(g.tree, path);
  if (!n || n->leaf) return g;
  // The bar stays inside the region with both panes non-empty.
  const double room = std::max(0.0, std::min(n->ratio, 1.0 - n->ratio) - 0.01);
  n->thickness = std::clamp(thickness, 0.0, room);
  lockChain(g, path);
  return g;
}

FacadeGrammar withLeafLockToggled(FacadeGrammar g, const std::string& path) {
  auto& l = g.constraints.leaves;
  auto it = std::find(l.begin(), l.end(), path);
  if (it != l.end()) {
    l.erase(it);
  } else {
    // A leaf cannot be both a fixed split and a no-split leaf.
    auto& f = g.constraints.fixed;
    f.erase(std::remove_if(f.begin(), f.end(), [&](const grammar::Production& q) { return q.region == path; }), f.end());
    l.push_back(path);
  }
  return g;
}

FacadeGrammar withSplitUnlocked(FacadeGrammar g, const std::string& path) {
  auto& f = g.constraints.fixed;
  f.erase(std::remove_if(f.begin(), f.end(), [&](const grammar::Production& q) { return q.region == path; }), f.end());
  return g;
}

FacadeGrammar withSplitAdded(FacadeGrammar g, const std::string& path, grammar::SplitOp op, double ratio) {
  grammar::ParseNode* n = findMutable(g.tree, path);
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
  n->children.assign(2, grammar::ParseNode());
  n->children[0].path = path + "/0";
  n->children[1].path = path + "/1";
  // A pane that was locked "no split" is split now by the user's choice.
  auto& l = g.constraints.leaves;
  l.erase(std::remove(l.begin(), l.end(), path), l.end());
  lockChain(g, path);
  g.partitions = g.tree.leafCount();
  return g;
}

FacadeGrammar withSplitRemoved(FacadeGrammar g, const std::string& path) {
  grammar::ParseNode* n = findMutable(g.tree, path);
  if (!n || n->leaf) return g;
  const int after = g.tree.leafCount() - n->leafCount() + 1;
  if (after < 2) return g;
  n->leaf = true;
  n->children.clear();
  // Locks of the removed split and of everything below it go (a region "path/..." no longer
  // exists); the splits above it stay as they were.
  const auto below = [&](const std::string& q) { return q == path || q.rfind(path + "/", 0) == 0; };
  auto& f = g.constraints.fixed;
  f.erase(std::remove_if(f.begin(), f.end(), [&](const grammar::Production& q) { return below(q.region); }), f.end());
  auto& l = g.constraints.leaves;
  l.erase(std::remove_if(l.begin(), l.end(), below), l.end());
  g.spreads.erase(std::remove_if(g.spreads.begin(), g.spreads.end(),
                                 [&](const grammar::RuleSpread& s) { return below(s.region); }),
                  g.spreads.end());
  g.partitions = g.tree.leafCount();
  return g;
}

// --- FacadeOptions -------------------------------------------------------------------------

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
    o.lattice.rectangles.max_rectangles = numberAt<int>(l, "max_rectangles", o.lattice.rectangles.max_rectangles, w);
    o.lattice.rectangles.tau_theta = numberAt<double>(l, "tau_theta", o.lattice.rectangles.tau_theta, w);
    o.lattice.rectangles.coverage_threshold =
        numberAt<double>(l, "edge_coverage", o.lattice.rectangles.coverage_threshold, w);
    o.lattice.mcmc.iterations = numberAt<int>(l, "iterations", o.lattice.mcmc.iterations, w);
    o.lattice.mcmc.burn_in = numberAt<int>(l, "burn_in", o.lattice.mcmc.burn_in, w);
    o.lattice.mcmc.seed = numberAt<std::uint64_t>(l, "seed", o.lattice.mcmc.seed, w);
    o.lattice.model.gamma = numberAt<double>(l, "gamma", o.lattice.model.gamma, w);
    o.lattice.model.gamma_points = numberAt<double>(l, "gamma_points", o.lattice.model.gamma_points, w);
    o.lattice.model.beta = numberAt<double>(l, "beta", o.lattice.model.beta, w);
    o.lattice.min_lattice_nodes = numberAt<int>(l, "min_lattice_nodes", o.lattice.min_lattice_nodes, w);
  }
  if (g.is_object()) {
    const std::string w = where + ".grammar";
    o.grammar.partitions = numberAt<int>(g, "partitions", o.grammar.partitions, w);
    o.grammar.iterations = numberAt<int>(g, "iterations", o.grammar.iterations, w);
    o.grammar.burn_in = numberAt<int>(g, "burn_in", o.grammar.burn_in, w);
    o.grammar.seed = numberAt<std::uint64_t>(g, "seed", o.grammar.seed, w);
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

void FacadeDocument::setLattice(FacadeLattice lattice) {
  lattice_ = std::move(lattice);
  if (selectedNode_ >= lattice_.nodeCount()) selectedNode_ = -1;
  Q_EMIT latticeChanged();
}

void FacadeDocument::setGrammar(FacadeGrammar grammar) {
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
  if (showWall_ == show) return;
  showWall_ = show;
  Q_EMIT viewStateChanged();
}

void FacadeDocument::setShowBricks(bool show) {
  if (showBricks_ == show) return;
  showBricks_ = show;
  Q_EMIT viewStateChanged();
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
  if (showTokens_ == show) return;
  showTokens_ = show;
  Q_EMIT viewStateChanged();
}

void FacadeDocument::setSelectedNode(int node) {
  if (selectedNode_ == node) return;
  selectedNode_ = node;
  Q_EMIT viewStateChanged();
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
    if (f.contains("lattice")) setLattice(FacadeLattice::fromJson(f["lattice"], "corrections.facade.lattice"));
    if (f.contains("grammar")) setGrammar(FacadeGrammar::fromJson(f["grammar"], "corrections.facade.grammar"));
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
