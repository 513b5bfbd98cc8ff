#include "engine/lattice/edits.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/io/json_values.h"
#include "engine/lattice/model.h"
#include "engine/lattice/token.h"

namespace fl::lattice {

namespace {

nlohmann::json edgeJson(const EdgeRef& e) {
  return {{"from", e.from}, {"to", e.to}, {"dir", e.dir == Dir::Right ? "right" : "up"}};
}

EdgeRef edgeFrom(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object() || !j.contains("from") || !j.contains("to") || !j["from"].is_number_integer() ||
      !j["to"].is_number_integer())
    throw InputError(where, "an edge needs integer \"from\" and \"to\"");
  EdgeRef e;
  e.from = j["from"].get<int>();
  e.to = j["to"].get<int>();
  const std::string d = j.value("dir", std::string("right"));
  if (d != "right" && d != "up") throw InputError(where + ".dir", "must be \"right\" or \"up\"");
  e.dir = d == "right" ? Dir::Right : Dir::Up;
  return e;
}

bool contains(const std::vector<EdgeRef>& v, const EdgeRef& e) {
  return std::find(v.begin(), v.end(), e) != v.end();
}

void erase(std::vector<EdgeRef>& v, const EdgeRef& e) {
  v.erase(std::remove(v.begin(), v.end(), e), v.end());
}

}  // namespace
// --- EditableLattice -----------------------------------------------------------------------

bool EditableLattice::isDeleted(int node) const {
  const auto& d = constraints.deleted_nodes;
  return std::find(d.begin(), d.end(), node) != d.end();
}

bool EditableLattice::isEdited(int node) const {
  return std::any_of(constraints.edited_quads.begin(), constraints.edited_quads.end(),
                     [node](const auto& e) { return e.first == node; });
}

bool EditableLattice::isPinned(const EdgeRef& e) const { return contains(constraints.pinned, e); }
bool EditableLattice::isForbidden(const EdgeRef& e) const { return contains(constraints.forbidden, e); }
bool EditableLattice::hasEdge(const EdgeRef& e) const { return contains(edges, e); }

std::vector<int> EditableLattice::componentOf() const {
  std::vector<int> c(nodes.size(), -1);
  for (std::size_t li = 0; li < lattices.size(); ++li)
    for (int v : lattices[li].nodes)
      if (v >= 0 && v < static_cast<int>(c.size())) c[static_cast<std::size_t>(v)] = static_cast<int>(li);
  return c;
}

EditableLattice::Structure EditableLattice::structure() const {
  Structure st;
  st.graph.tokens = nodes;
  st.graph.kind = kind;
  const int n = static_cast<int>(nodes.size());
  // The window unary the nodes were solved with (learned evidence; 0 for a node added since):
  // latticeWindows applies the learned evidence's size rule to a graph with a unary, so an edit's
  // rebuild keeps the windows discovery kept.
  if (learned_evidence || heatmap || (graph && !graph->unary.empty())) {
    st.graph.unary.assign(static_cast<std::size_t>(n), 0.0);
    if (graph)
      for (int i = 0; i < n && i < static_cast<int>(graph->unary.size()); ++i)
        st.graph.unary[static_cast<std::size_t>(i)] = graph->unary[static_cast<std::size_t>(i)];
  }
  st.state = LatticeState(n);
  for (const auto& e : edges)
    if (e.from >= 0 && e.from < n && e.to >= 0 && e.to < n) st.state.setEdge(e.from, e.to, e.dir, 0.0);
  return st;
}

void EditableLattice::refresh() {
  // The engine's own rule (solveLattice): added nodes appended, edited quads replaced.
  nodes = base_tokens;
  for (const auto& q : constraints.added_nodes) nodes.push_back(tokenFromCorners(q, 1.0));
  for (const auto& [id, q] : constraints.edited_quads) {
    if (id < 0 || id >= static_cast<int>(nodes.size())) continue;
    const Token old = nodes[static_cast<std::size_t>(id)];
    Token t = tokenFromCorners(q, old.score);
    t.alignment = old.alignment;
    nodes[static_cast<std::size_t>(id)] = t;
  }
  // Lattices and windows of the current configuration (only the tokens are needed).
  const auto [g, s] = structure();
  const int n = static_cast<int>(nodes.size());
  lattices = n > 0 ? extractLattices(g, s, min_lattice_nodes) : std::vector<Lattice>{};
  if (lattices.empty()) {
    selected = 0;
    windows.clear();
  } else {
    selected = std::clamp(selected, 0, static_cast<int>(lattices.size()) - 1);
    windows = latticeWindows(g, s, lattices[static_cast<std::size_t>(selected)]);
  }
}

EditableLattice EditableLattice::fromResult(const LatticeResult& r, std::vector<Token> tokens,
                                        LatticeConstraints constraints, int minLatticeNodes) {
  EditableLattice l;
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
  l.graph = std::make_shared<const LatticeGraph>(r.graph);
  l.heatmap = r.heatmap;
  l.learned_evidence = r.heatmap != nullptr;
  l.refresh();
  return l;
}

nlohmann::json EditableLattice::exportJson() const {
  LatticeResult r;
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
  nlohmann::json j = lattice::toJson(r);  // the engine's lattice.json
  j["constraints"] = constraints.toJson();
  j["selected_lattice"] = selected;
  return j;
}

nlohmann::json EditableLattice::toJson() const {
  nlohmann::json j;
  j["image"] = {{"width", image_size.width}, {"height", image_size.height}};
  j["kind"] = kind == TokenKind::Quad ? "quad" : "point";
  j["tokens"] = nlohmann::json::array();
  for (const auto& t : base_tokens)
    j["tokens"].push_back({{"quad", io::quadToJson(t.quad)}, {"score", t.score}, {"alignment", t.alignment}});
  j["constraints"] = constraints.toJson();
  j["edges"] = nlohmann::json::array();
  for (const auto& e : edges) j["edges"].push_back(edgeJson(e));
  j["min_lattice_nodes"] = min_lattice_nodes;
  j["selected_lattice"] = selected;
  j["evidence"] = learned_evidence ? "learned" : "thesis";
  j["mcmc"] = {{"iterations", iterations}, {"accepted", accepted}, {"best_log_posterior", best_log_posterior},
               {"trace", trace}};
  j["timings_ms"] = {{"rectify", timings_ms.rectify}, {"tokens", timings_ms.tokens},
                     {"graph", timings_ms.graph}, {"mcmc", timings_ms.mcmc}};
  if (!message.empty()) j["message"] = message;
  return j;
}

EditableLattice EditableLattice::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where, "must be an object");
  EditableLattice l;
  if (j.contains("image")) {
    l.image_size.width = io::numberOr<int>(j["image"], "width", 0, where + ".image");
    l.image_size.height = io::numberOr<int>(j["image"], "height", 0, where + ".image");
  }
  l.kind = j.value("kind", std::string("quad")) == "point" ? TokenKind::Point : TokenKind::Quad;
  if (j.contains("tokens")) {
    if (!j["tokens"].is_array()) throw InputError(where + ".tokens", "must be an array");
    for (std::size_t i = 0; i < j["tokens"].size(); ++i) {
      const auto& t = j["tokens"][i];
      const std::string w = where + ".tokens[" + std::to_string(i) + "]";
      if (!t.is_object() || !t.contains("quad")) throw InputError(w, "needs a \"quad\"");
      const Quad q = io::quadFromJson(t["quad"], w + ".quad");
      Token tok = tokenFromCorners(q, io::numberOr<double>(t, "score", 1.0, w));
      tok.quad = q;  // stored in the tokenizer's own order
      tok.alignment = io::numberOr<double>(t, "alignment", 1.0, w);
      l.base_tokens.push_back(tok);
    }
  }
  if (j.contains("constraints")) l.constraints = LatticeConstraints::fromJson(j["constraints"], where + ".constraints");
  l.constraints.initial_edges.clear();
  const int n = static_cast<int>(l.base_tokens.size() + l.constraints.added_nodes.size());
  auto checkEdge = [&](const EdgeRef& e, const std::string& w) {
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
      const EdgeRef e = edgeFrom(j["edges"][i], w);
      checkEdge(e, w);
      l.edges.push_back(e);
    }
  }
  l.min_lattice_nodes = std::max(2, io::numberOr<int>(j, "min_lattice_nodes", 5, where));
  l.selected = std::max(0, io::numberOr<int>(j, "selected_lattice", 0, where));
  if (j.contains("evidence")) {
    if (!j["evidence"].is_string() || (j["evidence"] != "learned" && j["evidence"] != "thesis"))
      throw InputError(where + ".evidence", "must be \"learned\" or \"thesis\"");
    l.learned_evidence = j["evidence"] == "learned";
  }
  if (j.contains("mcmc")) {
    const auto& m = j["mcmc"];
    l.iterations = io::numberOr<int>(m, "iterations", 0, where + ".mcmc");
    l.accepted = io::numberOr<int>(m, "accepted", 0, where + ".mcmc");
    l.best_log_posterior = io::numberOr<double>(m, "best_log_posterior", 0.0, where + ".mcmc");
    if (m.contains("trace") && m["trace"].is_array())
      for (const auto& v : m["trace"])
        if (v.is_number()) l.trace.push_back(v.get<double>());
  }
  if (j.contains("timings_ms")) {
    const auto& t = j["timings_ms"];
    l.timings_ms.rectify = io::numberOr<double>(t, "rectify", 0.0, where + ".timings_ms");
    l.timings_ms.tokens = io::numberOr<double>(t, "tokens", 0.0, where + ".timings_ms");
    l.timings_ms.graph = io::numberOr<double>(t, "graph", 0.0, where + ".timings_ms");
    l.timings_ms.mcmc = io::numberOr<double>(t, "mcmc", 0.0, where + ".timings_ms");
  }
  l.message = j.value("message", std::string());
  l.refresh();
  return l;
}

EdgeRef edgeBetween(const EditableLattice& l, int a, int b) {
  const cv::Point2d d = l.nodes[static_cast<std::size_t>(b)].center - l.nodes[static_cast<std::size_t>(a)].center;
  EdgeRef e;
  if (std::abs(d.x) >= std::abs(d.y)) {  // horizontal: from the left node to the right one
    e.dir = Dir::Right;
    e.from = d.x >= 0 ? a : b;
    e.to = d.x >= 0 ? b : a;
  } else {  // vertical: "up" goes from the lower node to the one above (image y down)
    e.dir = Dir::Up;
    e.from = d.y <= 0 ? a : b;
    e.to = d.y <= 0 ? b : a;
  }
  return e;
}

EditableLattice withCornerMoved(EditableLattice l, int node, int corner, const cv::Point2d& pos) {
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

EditableLattice withEdgeAdded(EditableLattice l, int a, int b) {
  if (a == b || a < 0 || b < 0 || a >= l.nodeCount() || b >= l.nodeCount()) return l;
  const EdgeRef e = edgeBetween(l, a, b);
  // A node has one link per direction: the new edge replaces from's old d-link and to's old
  // reverse link (as LatticeState::setEdge), and unpins them.
  auto clash = [&](const EdgeRef& o) {
    return o.dir == e.dir && (o.from == e.from || o.to == e.to) && !(o == e);
  };
  for (const auto& o : std::vector<EdgeRef>(l.edges))
    if (clash(o)) erase(l.edges, o);
  for (const auto& o : std::vector<EdgeRef>(l.constraints.pinned))
    if (clash(o)) erase(l.constraints.pinned, o);
  erase(l.constraints.forbidden, e);
  auto& del = l.constraints.deleted_nodes;
  del.erase(std::remove_if(del.begin(), del.end(), [&](int v) { return v == e.from || v == e.to; }), del.end());
  if (!contains(l.constraints.pinned, e)) l.constraints.pinned.push_back(e);
  if (!contains(l.edges, e)) l.edges.push_back(e);
  l.refresh();
  return l;
}

EditableLattice withEdgeRemoved(EditableLattice l, const EdgeRef& e) {
  erase(l.edges, e);
  erase(l.constraints.pinned, e);
  if (!contains(l.constraints.forbidden, e)) l.constraints.forbidden.push_back(e);
  l.refresh();
  return l;
}

EditableLattice withNodeAdded(EditableLattice l, const Quad& quad) {
  l.constraints.added_nodes.push_back(quad);
  l.refresh();
  return l;
}

EditableLattice withNodeDeleted(EditableLattice l, int node) {
  if (node < 0 || node >= l.nodeCount() || l.isDeleted(node)) return l;
  auto touches = [node](const EdgeRef& e) { return e.from == node || e.to == node; };
  l.edges.erase(std::remove_if(l.edges.begin(), l.edges.end(), touches), l.edges.end());
  auto& p = l.constraints.pinned;
  p.erase(std::remove_if(p.begin(), p.end(), touches), p.end());
  l.constraints.deleted_nodes.push_back(node);
  l.refresh();
  return l;
}

// --- Re-solve ----------------------------------------------------------------------------

LatticeResult resolveLattice(const cv::Mat& image, const EditableLattice& l, const LatticeOptions& options,
                             const LatticeConstraints& constraints, const JobContext& ctx,
                             const McmcObserver& observer) {
  if (!l.learned_evidence && !l.heatmap)
    return solveLattice(l.base_tokens, l.kind, image, options, constraints, ctx, observer);
  if (image.empty()) throw InputError("image", "the image is empty");
  // discoverLattice's learned path: the work scale, the heatmap there, the evidence's γ and β.
  const double scale = static_cast<double>(options.learned_solve_side) / std::max(image.cols, image.rows);
  cv::Mat work = image;
  if (scale != 1.0) cv::resize(image, work, cv::Size(), scale, scale, scale < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
  LatticeOptions o = options;
  std::shared_ptr<const WindowHeatmap> heat = l.heatmap;
  if (!heat) {
    if (!options.window_model)
      throw InputError("window_model", "the lattice was found with the learned window evidence: a re-solve needs "
                                       "the window model (or the heatmap of that discovery)");
    ctx.setStage("window evidence");
    const WindowHeatmap atWork = options.window_model->heatmap(work, options.evidence, ctx.sub(0.0, 0.2));
    heat = std::make_shared<const WindowHeatmap>(atWork.rescaled(1.0 / scale));
  }
  o.heatmap = std::make_shared<const WindowHeatmap>(heat->rescaled(scale));
  o.model.gamma = options.evidence.gamma;
  o.model.beta = options.evidence.beta;
  auto scaled = [](Quad q, double f) {
    for (auto& p : q) p *= f;
    return q;
  };
  std::vector<Token> tokens = l.base_tokens;
  for (auto& t : tokens) {
    t.quad = scaled(t.quad, scale);
    t.center *= scale;
  }
  LatticeConstraints c = constraints;
  for (auto& q : c.added_nodes) q = scaled(q, scale);
  for (auto& [id, q] : c.edited_quads) q = scaled(q, scale);
  LatticeResult r = solveLattice(std::move(tokens), l.kind, work, o, c, l.heatmap ? ctx : ctx.sub(0.2, 1.0), observer);
  const double inv = 1.0 / scale;
  for (auto& t : r.graph.tokens) {
    t.quad = scaled(t.quad, inv);
    t.center *= inv;
  }
  for (auto& w : r.windows) w.quad = scaled(w.quad, inv);
  for (auto& w : r.detections) w.quad = scaled(w.quad, inv);
  r.image_size = image.size();
  r.heatmap = heat;
  return r;
}

// --- Adding a found lattice (Find Windows Like This) --------------------------------------

namespace {

// The same window: centres closer than a third of the smaller node's smaller side (NCC peaks sit
// on the window centre; a pane of the same window is at least that far off its frame's centre,
// so it is not merged into it).
bool sameWindow(const Token& a, const Token& b) {
  const double side = std::min({tokenWidth(a), tokenHeight(a), tokenWidth(b), tokenHeight(b)});
  return cv::norm(a.center - b.center) < side / 3.0;
}

int remapId(int id, int oldTokens, int inserted) { return id >= oldTokens ? id + inserted : id; }

void remapEdges(std::vector<EdgeRef>& edges, int oldTokens, int inserted) {
  for (auto& e : edges) {
    e.from = remapId(e.from, oldTokens, inserted);
    e.to = remapId(e.to, oldTokens, inserted);
  }
}

// The lattice of `l` holding the node nearest `p` (-1: none).
int latticeNear(const EditableLattice& l, const cv::Point2d& p) {
  int best = -1;
  double bestD = std::numeric_limits<double>::max();
  for (std::size_t k = 0; k < l.lattices.size(); ++k)
    for (int v : l.lattices[k].nodes) {
      const double d = cv::norm(l.nodes[static_cast<std::size_t>(v)].center - p);
      if (d < bestD) {
        bestD = d;
        best = static_cast<int>(k);
      }
    }
  return best;
}

// The nodes that are windows of some lattice of `l`.
std::set<int> windowNodes(const EditableLattice& l) {
  std::set<int> out;
  if (l.lattices.empty()) return out;
  const auto [g, s] = l.structure();
  for (const auto& one : l.lattices)
    for (const auto& w : latticeWindows(g, s, one))
      if (w.node >= 0) out.insert(w.node);
  return out;
}

}  // namespace

EditableLattice withLatticeAdded(EditableLattice cur, const EditableLattice& found, const cv::Rect2d& drawn,
                               LatticeAddReport* report) {
  LatticeAddReport rep;
  const cv::Point2d centre(drawn.x + drawn.width / 2, drawn.y + drawn.height / 2);
  // The found lattices' windows only: their other nodes (a pane reached another way, a quad of
  // an odd size) are no windows of their own (latticeWindows), and added they would be noise.
  const std::set<int> foundNodes = windowNodes(found);
  rep.found_nodes = static_cast<int>(foundNodes.size());
  if (cur.empty()) {
    EditableLattice out = found;
    const int sel = latticeNear(out, centre);
    if (sel >= 0) {
      out.selected = sel;
      out.refresh();
    }
    rep.new_nodes = rep.found_nodes;
    rep.new_edges = static_cast<int>(out.edges.size());
    rep.selected = out.lattices.empty() ? -1 : out.selected;
    rep.windows = static_cast<int>(out.windows.size());
    if (report) *report = rep;
    return out;
  }

  // Each found node: a current node (same window), deleted (-2), or a new token (its index).
  const int oldTokens = static_cast<int>(cur.base_tokens.size());
  std::vector<int> target(found.nodes.size(), -1);
  std::vector<Token> appended;
  const std::vector<int> inLattice = cur.componentOf();
  for (int v : foundNodes) {
    const Token& t = found.nodes[static_cast<std::size_t>(v)];
    int match = -1;
    double bestD = std::numeric_limits<double>::max();
    for (int k = 0; k < cur.nodeCount(); ++k) {
      const Token& c = cur.nodes[static_cast<std::size_t>(k)];
      if (!sameWindow(t, c)) continue;
      const double d = cv::norm(t.center - c.center);
      if (d < bestD) {
        bestD = d;
        match = k;
      }
    }
    if (match < 0) {
      // Overlapping a window of a current lattice without sitting on its centre: the same
      // window seen another way (texels do not overlap, §5.1). The current node stays.
      bestD = std::numeric_limits<double>::max();
      for (int k = 0; k < cur.nodeCount(); ++k) {
        const Token& c = cur.nodes[static_cast<std::size_t>(k)];
        if (inLattice[static_cast<std::size_t>(k)] < 0 || !quadsOverlap(t, c)) continue;
        const double d = cv::norm(t.center - c.center);
        if (d < bestD) {
          bestD = d;
          match = k;
        }
      }
    }
    if (match >= 0 && cur.isDeleted(match)) {
      target[static_cast<std::size_t>(v)] = -2;
      ++rep.skipped_deleted;
    } else if (match >= 0) {
      target[static_cast<std::size_t>(v)] = match;  // an id in the current numbering (remapped below)
      ++rep.matched_nodes;
    } else {
      target[static_cast<std::size_t>(v)] = -3 - static_cast<int>(appended.size());  // new token
      appended.push_back(t);
    }
  }
  rep.new_nodes = static_cast<int>(appended.size());
  const int inserted = rep.new_nodes;

  // Renumber: the new tokens go after the current ones, the added nodes after them.
  auto& c = cur.constraints;
  remapEdges(cur.edges, oldTokens, inserted);
  remapEdges(c.pinned, oldTokens, inserted);
  remapEdges(c.forbidden, oldTokens, inserted);
  for (auto& [id, q] : c.edited_quads) id = remapId(id, oldTokens, inserted);
  for (int& id : c.deleted_nodes) id = remapId(id, oldTokens, inserted);
  for (int& t : target) {
    if (t >= 0)
      t = remapId(t, oldTokens, inserted);
    else if (t <= -3)
      t = oldTokens + (-3 - t);
  }
  cur.base_tokens.insert(cur.base_tokens.end(), appended.begin(), appended.end());

  // Links of the current configuration (renumbered), then the found edges where both ends are
  // free in that direction.
  const int n = static_cast<int>(cur.base_tokens.size() + c.added_nodes.size());
  std::vector<int> right(static_cast<std::size_t>(n), -1), up(right), left(right), down(right);
  for (const auto& e : cur.edges) {
    if (e.from < 0 || e.from >= n || e.to < 0 || e.to >= n) continue;
    (e.dir == Dir::Right ? right : up)[static_cast<std::size_t>(e.from)] = e.to;
    (e.dir == Dir::Right ? left : down)[static_cast<std::size_t>(e.to)] = e.from;
  }
  for (const auto& fe : found.edges) {
    if (fe.from < 0 || fe.to < 0 || fe.from >= static_cast<int>(target.size()) ||
        fe.to >= static_cast<int>(target.size()))
      continue;
    const int a = target[static_cast<std::size_t>(fe.from)], b = target[static_cast<std::size_t>(fe.to)];
    if (a < 0 || b < 0 || a == b) continue;  // not in a found lattice, or on a deleted node
    const EdgeRef e{a, b, fe.dir};
    auto& fwd = fe.dir == Dir::Right ? right : up;
    auto& rev = fe.dir == Dir::Right ? left : down;
    const bool exists = fwd[static_cast<std::size_t>(a)] == b;
    if (exists) continue;
    if (fwd[static_cast<std::size_t>(a)] >= 0 || rev[static_cast<std::size_t>(b)] >= 0 ||
        std::find(c.forbidden.begin(), c.forbidden.end(), e) != c.forbidden.end()) {
      ++rep.kept_edges;
      continue;
    }
    fwd[static_cast<std::size_t>(a)] = b;
    rev[static_cast<std::size_t>(b)] = a;
    cur.edges.push_back(e);
    ++rep.new_edges;
  }
  // The solver's graph was of the old tokens (its heat map would name the wrong nodes): the next
  // Re-solve builds the graph of all of them.
  cur.graph.reset();
  cur.refresh();
  const int sel = latticeNear(cur, centre);
  if (sel >= 0 && sel != cur.selected) {
    cur.selected = sel;
    cur.refresh();
  }
  rep.selected = cur.lattices.empty() ? -1 : cur.selected;
  rep.windows = static_cast<int>(cur.windows.size());
  if (report) *report = rep;
  return cur;
}

std::vector<int> windowsPerLattice(const EditableLattice& l) {
  std::vector<int> out;
  if (l.lattices.empty()) return out;
  const auto [g, s] = l.structure();
  for (const auto& one : l.lattices) out.push_back(static_cast<int>(latticeWindows(g, s, one).size()));
  return out;
}

}  // namespace fl::lattice
