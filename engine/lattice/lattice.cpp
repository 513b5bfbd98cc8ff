#include "engine/lattice/lattice.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/image_convert.h"
#include "engine/geometry/polygon.h"
#include "engine/io/json_depth.h"
#include "engine/lattice/lattice_internal.h"

namespace fl::lattice {

TokenizerKind tokenizerFromString(const std::string& name) {
  if (name == "rectangles") return TokenizerKind::Rectangles;
  if (name == "dots") return TokenizerKind::Dots;
  if (name == "mser") return TokenizerKind::Mser;
  if (name == "ncc") return TokenizerKind::Ncc;
  if (name == "learned") return TokenizerKind::Learned;
  throw OptionError("tokenizer", "unknown tokenizer '" + name + "' (rectangles, dots, mser, ncc or learned)");
}

std::string toString(TokenizerKind kind) {
  switch (kind) {
    case TokenizerKind::Rectangles: return "rectangles";
    case TokenizerKind::Dots: return "dots";
    case TokenizerKind::Mser: return "mser";
    case TokenizerKind::Ncc: return "ncc";
    case TokenizerKind::Learned: return "learned";
  }
  return "?";
}

void LatticeOptions::Check() const {
  rectangles.Check();
  dots.Check();
  mser.Check();
  ncc.Check();
  model.Check();
  mcmc.Check();
  require(min_lattice_nodes >= 2, "min_lattice_nodes", "must be >= 2");
  require(learned_min_lattice_nodes >= 2, "learned_min_lattice_nodes", "must be >= 2");
  require(min_image_side >= 4, "min_image_side", "must be >= 4");
  require(max_image_side >= min_image_side, "max_image_side", "must be >= min_image_side");
  require(rectified_tau_theta > 0 && rectified_tau_theta < 1, "rectified_tau_theta", "must be in (0, 1)");
  evidence.Check();
  require(learned_solve_side >= 64 && learned_solve_side <= 4096, "learned_solve_side", "must be in [64, 4096] px");
  require(residual_rounds >= 0 && residual_rounds <= 8, "residual_rounds", "must be in [0, 8]");
  require(attach_min_heat > 0 && attach_min_heat <= 1, "attach_min_heat", "must be in (0, 1]");
  require(like_min_patch_heat >= 0 && like_min_patch_heat <= 1, "like_min_patch_heat", "must be in [0, 1]");
  require(like_size_ratio >= 1 && like_size_ratio <= 4, "like_size_ratio", "must be in [1, 4]");
  require(bootstrap_rounds >= 0 && bootstrap_rounds <= 4, "bootstrap_rounds", "must be in [0, 4]");
  require(tokenizer != TokenizerKind::Learned || window_model || heatmap, "window_model",
          "the learned tokenizer needs a loaded window model (WindowModel::load) or its heatmap");
}

// --- constraints ------------------------------------------------------------------------------

bool LatticeConstraints::empty() const {
  return pinned.empty() && forbidden.empty() && initial_edges.empty() && added_nodes.empty() &&
         edited_quads.empty() && deleted_nodes.empty();
}

namespace {

std::string fieldName(const std::string& where, const std::string& key, std::size_t i) {
  return where + ": " + key + "[" + std::to_string(i) + "]";
}

int parseId(const nlohmann::json& v, const std::string& field) {
  if (!v.is_number_integer() || v.get<long long>() < 0 || v.get<long long>() > 10'000'000)
    throw InputError(field, "must be a non-negative integer node id");
  return static_cast<int>(v.get<long long>());
}

EdgeRef parseEdge(const nlohmann::json& e, const std::string& field) {
  if (!e.is_object()) throw InputError(field, "must be an object {\"from\", \"to\", \"dir\"}");
  if (!e.contains("from") || !e.contains("to"))
    throw InputError(field, "needs \"from\" and \"to\"");
  EdgeRef r;
  r.from = parseId(e["from"], field + ".from");
  r.to = parseId(e["to"], field + ".to");
  const std::string dir = e.value("dir", std::string("right"));
  if (dir == "right") {
    r.dir = Dir::Right;
  } else if (dir == "up") {
    r.dir = Dir::Up;
  } else if (dir == "left" || dir == "down") {
    std::swap(r.from, r.to);
    r.dir = dir == "left" ? Dir::Right : Dir::Up;
  } else {
    throw InputError(field + ".dir", "must be \"right\", \"up\", \"left\" or \"down\", not \"" + dir + "\"");
  }
  if (r.from == r.to) throw InputError(field, "an edge needs two different nodes");
  return r;
}

std::array<cv::Point2d, 4> parseQuad(const nlohmann::json& q, const std::string& field) {
  if (!q.is_array() || q.size() != 4) throw InputError(field, "a quad is 4 points [[x,y],...]");
  std::array<cv::Point2d, 4> out;
  for (std::size_t k = 0; k < 4; ++k) {
    const auto& p = q[k];
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
      throw InputError(field + "[" + std::to_string(k) + "]", "a point is [x, y] (numbers)");
    const double x = p[0].get<double>(), y = p[1].get<double>();
    if (!std::isfinite(x) || !std::isfinite(y) || std::abs(x) > 1e7 || std::abs(y) > 1e7)
      throw InputError(field + "[" + std::to_string(k) + "]", "coordinates must be finite");
    out[k] = {x, y};
  }
  return out;
}

nlohmann::json edgeJson(const EdgeRef& e) {
  return {{"from", e.from}, {"to", e.to}, {"dir", e.dir == Dir::Right ? "right" : "up"}};
}

nlohmann::json quadJson(const std::array<cv::Point2d, 4>& q) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : q) a.push_back({p.x, p.y});
  return a;
}

}  // namespace

LatticeConstraints LatticeConstraints::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where, "the constraints file must hold a JSON object");
  static const char* known[] = {"pinned", "forbidden", "added_nodes", "edited_quads",
                                "deleted_nodes", "initial_edges", "version"};
  for (auto it = j.begin(); it != j.end(); ++it)
    if (std::find_if(std::begin(known), std::end(known),
                     [&](const char* k) { return it.key() == k; }) == std::end(known))
      throw InputError(where + ": " + it.key(), "unknown key (expected pinned, forbidden, "
                       "added_nodes, edited_quads, deleted_nodes, initial_edges)");
  LatticeConstraints c;
  auto list = [&](const char* key) -> const nlohmann::json* {
    if (!j.contains(key)) return nullptr;
    if (!j[key].is_array()) throw InputError(where + ": " + key, "must be an array");
    return &j[key];
  };
  if (auto* a = list("pinned"))
    for (std::size_t i = 0; i < a->size(); ++i) c.pinned.push_back(parseEdge((*a)[i], fieldName(where, "pinned", i)));
  if (auto* a = list("forbidden"))
    for (std::size_t i = 0; i < a->size(); ++i) c.forbidden.push_back(parseEdge((*a)[i], fieldName(where, "forbidden", i)));
  if (auto* a = list("initial_edges"))
    for (std::size_t i = 0; i < a->size(); ++i) c.initial_edges.push_back(parseEdge((*a)[i], fieldName(where, "initial_edges", i)));
  if (auto* a = list("added_nodes"))
    for (std::size_t i = 0; i < a->size(); ++i) {
      const auto& e = (*a)[i];
      const std::string f = fieldName(where, "added_nodes", i);
      if (!e.is_object() || !e.contains("quad")) throw InputError(f, "needs \"quad\"");
      c.added_nodes.push_back(parseQuad(e["quad"], f + ".quad"));
    }
  if (auto* a = list("edited_quads"))
    for (std::size_t i = 0; i < a->size(); ++i) {
      const auto& e = (*a)[i];
      const std::string f = fieldName(where, "edited_quads", i);
      if (!e.is_object() || !e.contains("quad") || !e.contains("node"))
        throw InputError(f, "needs \"node\" and \"quad\"");
      c.edited_quads.emplace_back(parseId(e["node"], f + ".node"), parseQuad(e["quad"], f + ".quad"));
    }
  if (auto* a = list("deleted_nodes"))
    for (std::size_t i = 0; i < a->size(); ++i)
      c.deleted_nodes.push_back(parseId((*a)[i], fieldName(where, "deleted_nodes", i)));
  for (const auto& p : c.pinned)
    for (const auto& f : c.forbidden)
      if (p == f)
        throw InputError(where, "edge " + std::to_string(p.from) + "->" + std::to_string(p.to) +
                                    " is both pinned and forbidden");
  return c;
}

LatticeConstraints LatticeConstraints::load(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "cannot open the constraints file");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  io::checkJsonDepth(text, path.string());  // deep nesting would overflow the stack later
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {  // parse_error, but also out_of_range (1e400)
    throw InputError(path.string(), std::string("not valid JSON: ") + e.what());
  }
  return fromJson(j, path.string());
}

nlohmann::json LatticeConstraints::toJson() const {
  nlohmann::json j = nlohmann::json::object();
  auto edges = [](const std::vector<EdgeRef>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& e : v) a.push_back(edgeJson(e));
    return a;
  };
  j["pinned"] = edges(pinned);
  j["forbidden"] = edges(forbidden);
  j["initial_edges"] = edges(initial_edges);
  j["added_nodes"] = nlohmann::json::array();
  for (const auto& q : added_nodes) j["added_nodes"].push_back({{"quad", quadJson(q)}});
  j["edited_quads"] = nlohmann::json::array();
  for (const auto& [id, q] : edited_quads) j["edited_quads"].push_back({{"node", id}, {"quad", quadJson(q)}});
  j["deleted_nodes"] = deleted_nodes;
  return j;
}

// --- solving ----------------------------------------------------------------------------------

namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void checkNode(int id, int n, const std::string& field) {
  if (id < 0 || id >= n)
    throw InputError(field, "node " + std::to_string(id) + " does not exist (the lattice has " +
                                std::to_string(n) + " nodes)");
}

}  // namespace

namespace {

// Node ids of the constraints checked against the node count (tokens + added nodes).
void checkConstraintNodes(const LatticeConstraints& constraints, int nTok) {
  for (std::size_t i = 0; i < constraints.edited_quads.size(); ++i)
    checkNode(constraints.edited_quads[i].first, nTok + static_cast<int>(constraints.added_nodes.size()),
              "edited_quads[" + std::to_string(i) + "]");
  const int n = nTok + static_cast<int>(constraints.added_nodes.size());
  auto checkEdges = [&](const std::vector<EdgeRef>& v, const char* key) {
    for (std::size_t i = 0; i < v.size(); ++i) {
      const std::string f = std::string(key) + "[" + std::to_string(i) + "]";
      checkNode(v[i].from, n, f + ".from");
      checkNode(v[i].to, n, f + ".to");
    }
  };
  checkEdges(constraints.pinned, "pinned");
  checkEdges(constraints.forbidden, "forbidden");
  checkEdges(constraints.initial_edges, "initial_edges");
  for (std::size_t i = 0; i < constraints.deleted_nodes.size(); ++i)
    checkNode(constraints.deleted_nodes[i], n, "deleted_nodes[" + std::to_string(i) + "]");
}

// Added nodes appended, edited quads replaced (score and alignment of the token kept).
// Returns the ids of the changed nodes and the old centres of the edited ones.
std::vector<int> applyTokenEdits(std::vector<Token>& tokens, const LatticeConstraints& constraints,
                                 std::vector<cv::Point2d>* oldCentres) {
  std::vector<int> changed;
  for (const auto& q : constraints.added_nodes) {
    changed.push_back(static_cast<int>(tokens.size()));
    tokens.push_back(tokenFromCorners(q, 1.0));
  }
  for (const auto& [id, q] : constraints.edited_quads) {
    const Token old = tokens[static_cast<std::size_t>(id)];
    if (oldCentres) oldCentres->push_back(old.center);
    tokens[static_cast<std::size_t>(id)] = tokenFromCorners(q, old.score);
    tokens[static_cast<std::size_t>(id)].alignment = old.alignment;
    if (std::find(changed.begin(), changed.end(), id) == changed.end()) changed.push_back(id);
  }
  return changed;
}

// B_ovl (§5.3.2) only scores linked pairs, so two overlapping quads (a window and a skewed
// duplicate hypothesis of it) can still join one component through different neighbours.
// Texels do not overlap (§5.1 packing): within each component, of two overlapping nodes the
// weaker (alignment x sqrt(area), the window key of latticeWindows; a node with a pinned edge
// is never the weaker) is cut out, and each of its links is handed to the stronger node where
// that slot is free, the new pair does not overlap and the user did not forbid it (or delete
// one of its nodes). Returns the number of nodes cut out.
int enforceNoOverlap(const LatticeGraph& g, LatticeState& s, const LatticeConstraints& constraints) {
  const std::vector<EdgeRef>& pinned = constraints.pinned;
  if (g.kind != TokenKind::Quad) return 0;
  const int n = s.size();
  auto pinnedNode = [&](int v) {
    return std::any_of(pinned.begin(), pinned.end(), [&](const EdgeRef& e) { return e.from == v || e.to == v; });
  };
  auto key = [&](int v) {
    const Token& t = g.tokens[static_cast<std::size_t>(v)];
    return (pinnedNode(v) ? 1e12 : 0.0) + t.alignment * std::sqrt(tokenWidth(t) * tokenHeight(t));
  };
  auto degree = [&](int v) {
    const std::size_t k = static_cast<std::size_t>(v);
    return (s.right[k] >= 0) + (s.left[k] >= 0) + (s.up[k] >= 0) + (s.down[k] >= 0);
  };
  int cut = 0;
  // Components of the current state (BFS), their linked nodes in decreasing key order.
  std::vector<int> comp(static_cast<std::size_t>(n), -1);
  for (int start = 0; start < n; ++start) {
    if (comp[static_cast<std::size_t>(start)] >= 0 || degree(start) == 0) continue;
    std::vector<int> nodes{start};
    comp[static_cast<std::size_t>(start)] = start;
    for (std::size_t q = 0; q < nodes.size(); ++q) {
      const std::size_t k = static_cast<std::size_t>(nodes[q]);
      for (int w : {s.right[k], s.left[k], s.up[k], s.down[k]})
        if (w >= 0 && comp[static_cast<std::size_t>(w)] < 0) {
          comp[static_cast<std::size_t>(w)] = start;
          nodes.push_back(w);
        }
    }
    if (nodes.size() < 2) continue;
    std::stable_sort(nodes.begin(), nodes.end(), [&](int a, int b) { return key(a) > key(b); });
    std::vector<int> kept;
    for (int v : nodes) {
      int winner = -1;
      for (int k : kept)
        if (quadsOverlap(g.tokens[static_cast<std::size_t>(v)], g.tokens[static_cast<std::size_t>(k)])) {
          winner = k;
          break;
        }
      if (winner < 0 || pinnedNode(v)) {
        kept.push_back(v);
        continue;
      }
      // Hand v's links to the winner, then cut v out.
      const std::size_t kv = static_cast<std::size_t>(v);
      const int links[4] = {s.right[kv], s.up[kv], s.left[kv], s.down[kv]};
      for (int m = 0; m < 4; ++m) {
        if (m < 2) s.clearEdge(v, static_cast<Dir>(m));
        else if (links[m] >= 0) s.clearEdge(links[m], static_cast<Dir>(m - 2));
      }
      for (int m = 0; m < 4; ++m) {
        const int w = links[m];
        if (w < 0 || w == winner) continue;
        const Dir d = static_cast<Dir>(m % 2);
        const int from = m < 2 ? winner : w, to = m < 2 ? w : winner;
        if (s.link(from, d) >= 0 || s.reverseLink(to, d) >= 0) continue;
        if (quadsOverlap(g.tokens[static_cast<std::size_t>(from)], g.tokens[static_cast<std::size_t>(to)])) continue;
        const EdgeRef e{from, to, d};
        if (std::find(constraints.forbidden.begin(), constraints.forbidden.end(), e) != constraints.forbidden.end())
          continue;
        if (std::find_if(constraints.deleted_nodes.begin(), constraints.deleted_nodes.end(),
                         [&](int x) { return x == from || x == to; }) != constraints.deleted_nodes.end())
          continue;
        s.setEdge(from, to, d, g.logPairTerm(from, to, d));
      }
      ++cut;
    }
  }
  return cut;
}

// A correction must never make the lattice worse (local_resolve.h). In a warm-started solve
// with pinned edges (the editor's local re-solve after an added node, a redrawn quad or a
// pinned edge) the chain may re-decide the links near the edits, and on a real photo it left
// some of them with no link, or in a piece under min_lattice_nodes: nodes that were windows of
// the state the user corrected fell out of the lattice (CMP b0001: 71 windows before the
// edits, 62 after). Such a node gets back the links it had in the warm start wherever both
// slots are still free (or the chain linked its two neighbours over it: it goes back between
// them), the other end was not deleted, the user did not forbid the link and the node overlaps
// no linked node (a quad the user drew over it takes its place). Returns how many links were
// restored.
int keepFormerWindows(const LatticeGraph& g, LatticeState& best, const LatticeState& start,
                      const LatticeConstraints& constraints, int minNodes) {
  if (constraints.initial_edges.empty() || constraints.pinned.empty()) return 0;
  const int n = best.size();
  std::vector<char> was(static_cast<std::size_t>(n), 0), deleted(static_cast<std::size_t>(n), 0);
  for (const auto& l : extractLattices(g, start, minNodes))
    for (int v : l.nodes) was[static_cast<std::size_t>(v)] = 1;
  for (int v : constraints.deleted_nodes)
    if (v >= 0 && v < n) deleted[static_cast<std::size_t>(v)] = 1;
  auto linked = [&](int v) {
    const std::size_t k = static_cast<std::size_t>(v);
    return best.right[k] >= 0 || best.left[k] >= 0 || best.up[k] >= 0 || best.down[k] >= 0;
  };
  int restored = 0;
  for (int pass = 0; pass < 3; ++pass) {  // a restored link can bring a piece back to lattice size
    std::vector<char> now(static_cast<std::size_t>(n), 0);
    for (const auto& l : extractLattices(g, best, minNodes))
      for (int v : l.nodes) now[static_cast<std::size_t>(v)] = 1;
    int changed = 0;
    for (int v = 0; v < n; ++v) {
      const std::size_t k = static_cast<std::size_t>(v);
      if (!was[k] || now[k] || deleted[k]) continue;
      bool clash = false;
      for (int u = 0; u < n && !clash; ++u)
        clash = u != v && linked(u) && quadsOverlap(g.tokens[k], g.tokens[static_cast<std::size_t>(u)]);
      if (clash) continue;
      for (int d = 0; d < 2; ++d) {
        const Dir dir = static_cast<Dir>(d);
        // The chain re-linked v's two neighbours over it (a -> b where a -> v -> b was): v goes
        // back between them.
        const int a = start.reverseLink(v, dir), b = start.link(v, dir);
        if (a >= 0 && b >= 0 && best.link(a, dir) == b && !deleted[static_cast<std::size_t>(a)] &&
            !deleted[static_cast<std::size_t>(b)] && best.link(v, dir) < 0 && best.reverseLink(v, dir) < 0) {
          best.clearEdge(a, dir);
          best.setEdge(a, v, dir, g.logPairTerm(a, v, dir));
          best.setEdge(v, b, dir, g.logPairTerm(v, b, dir));
          changed += 2;
          continue;
        }
        // v's own link of this direction and the link into v, as they were.
        for (const EdgeRef e : {EdgeRef{v, start.link(v, dir), dir}, EdgeRef{start.reverseLink(v, dir), v, dir}}) {
          if (e.from < 0 || e.to < 0 || deleted[static_cast<std::size_t>(e.from)] || deleted[static_cast<std::size_t>(e.to)])
            continue;
          if (best.link(e.from, dir) >= 0 || best.reverseLink(e.to, dir) >= 0) continue;
          if (std::find(constraints.forbidden.begin(), constraints.forbidden.end(), e) != constraints.forbidden.end())
            continue;
          best.setEdge(e.from, e.to, dir, g.logPairTerm(e.from, e.to, dir));
          ++changed;
        }
      }
    }
    restored += changed;
    if (changed == 0) break;
  }
  return restored;
}

// Everything after the graph: forbidden/deleted candidates removed, start state (warm start
// or ML), MCMC with pinned edges, lattices, windows. res.graph holds the (edited) graph.
void solveOnGraph(LatticeResult& res, const LatticeOptions& options, const LatticeConstraints& constraints,
                  const McmcObserver& observer,
                  const JobContext& ctx) {
  LatticeGraph& g = res.graph;
  const int n = g.size();
  const int minNodes = options.latticeMinNodes();
  res.min_lattice_nodes = minNodes;
  // The window unary of every node, added and edited quads included (window_evidence.h).
  attachEvidence(g, options.heatmap.get(), options.evidence);
  for (const auto& f : constraints.forbidden) g.removeCandidate(f.from, f.to, f.dir);
  for (int v : constraints.deleted_nodes)
    for (int d = 0; d < 2; ++d) {
      const Dir dir = static_cast<Dir>(d);
      for (const auto& c : std::vector<Candidate>(g.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(v)])) g.removeCandidate(v, c.node, dir);
      for (const auto& c : std::vector<Candidate>(g.in[static_cast<std::size_t>(d)][static_cast<std::size_t>(v)])) g.removeCandidate(c.node, v, dir);
    }
  for (const auto& p : constraints.pinned)
    for (int v : constraints.deleted_nodes)
      if (p.from == v || p.to == v)
        throw InputError("pinned", "edge " + std::to_string(p.from) + "->" + std::to_string(p.to) +
                                       " touches deleted node " + std::to_string(v));
  if (n == 0) {
    res.message = "no tokens found (blank or featureless image): the lattice is empty";
    ctx.info(res.message);
    return;
  }

  // Start state: the warm start (the editor's current state) or the ML initialisation.
  const auto t0 = std::chrono::steady_clock::now();
  LatticeState init(n);
  if (!constraints.initial_edges.empty()) {
    for (const auto& e : constraints.initial_edges) {
      const bool forbidden = std::find(constraints.forbidden.begin(), constraints.forbidden.end(), e) !=
                             constraints.forbidden.end();
      const bool deleted = std::find_if(constraints.deleted_nodes.begin(), constraints.deleted_nodes.end(),
                                        [&](int v) { return v == e.from || v == e.to; }) !=
                           constraints.deleted_nodes.end();
      if (forbidden || deleted) continue;
      init.setEdge(e.from, e.to, e.dir, g.logPairTerm(e.from, e.to, e.dir));
    }
  } else {
    init = mlInitialState(g);
  }
  ctx.setStage("MCMC grouping");
  // The chain without its polish: the overlap cut first, so that the links of a node cut out
  // go to the node that stays (a user's quad pinned in place of a window takes the window's
  // links), then the polish (polishMap) and the cut again for what the polish linked.
  McmcOptions chain = options.mcmc;
  chain.polish_sweeps = 0;
  res.mcmc = runMcmc(g, init, chain, constraints.pinned, ctx, observer);
  bool changed = options.enforce_no_overlap && enforceNoOverlap(g, res.mcmc.best, constraints) > 0;
  if (options.mcmc.polish_sweeps > 0) {
    changed = polishMap(g, res.mcmc.best, constraints.pinned, options.mcmc.polish_sweeps) > 0 || changed;
    if (options.enforce_no_overlap) changed = enforceNoOverlap(g, res.mcmc.best, constraints) > 0 || changed;
  }
  changed = keepFormerWindows(g, res.mcmc.best, init, constraints, minNodes) > 0 || changed;
  res.timings_ms.mcmc = msSince(t0);

  if (changed) {
    res.mcmc.best_log_posterior = logPosterior(g, res.mcmc.best);
    // The observer's last snapshot is what lands: the MAP after the overlap cut.
    if (observer)
      observer(McmcSnapshot{options.mcmc.iterations, res.mcmc.accepted, res.mcmc.best_log_posterior,
                            res.mcmc.best_log_posterior, res.mcmc.best, res.mcmc.best, res.mcmc.trace});
  }
  res.edges = stateEdges(res.mcmc.best);
  res.lattices = extractLattices(g, res.mcmc.best, minNodes);
  if (!res.lattices.empty()) {
    res.windows = latticeWindows(g, res.mcmc.best, res.lattices.front());
    res.detections = allLatticeWindows(g, res.mcmc.best, res.lattices);
  } else {
    res.message = "no lattice found: no connected component has more than " +
                  std::to_string(minNodes - 1) + " nodes";
  }
}

}  // namespace

LatticeResult solveLattice(std::vector<Token> tokens, TokenKind kind, const cv::Mat& image,
                           const LatticeOptions& options, const LatticeConstraints& constraints,
                           const JobContext& ctx, const McmcObserver& observer) {
  options.Check();
  LatticeResult res;
  res.image_size = image.size();
  res.tokens = static_cast<int>(tokens.size());
  checkConstraintNodes(constraints, res.tokens);
  applyTokenEdits(tokens, constraints, nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  ctx.setStage("lattice graph");
  res.graph = buildGraph(std::move(tokens), kind, image, options.model, ctx.sub(0.0, 0.3));
  res.timings_ms.graph = msSince(t0);
  solveOnGraph(res, options, constraints, observer, ctx.sub(0.3, 1.0));
  return res;
}

LatticeSolver::LatticeSolver(std::vector<Token> tokens, TokenKind kind, const cv::Mat& image,
                             const LatticeOptions& options, const JobContext& ctx)
    : image_(image), options_(options), tokens_(static_cast<int>(tokens.size())) {
  options_.Check();
  const auto t0 = std::chrono::steady_clock::now();
  base_ = buildGraph(std::move(tokens), kind, image_, options_.model, ctx);
  build_ms_ = msSince(t0);
}

LatticeSolver::LatticeSolver(LatticeGraph graph, int tokens, const cv::Mat& image, const LatticeOptions& options)
    : base_(std::move(graph)), image_(image), options_(options), tokens_(tokens) {
  options_.Check();
  require(tokens_ >= 0 && tokens_ <= base_.size(), "tokens", "must be in [0, graph size]");
  if (tokens_ < base_.size() || !base_.pools) {
    // A result's graph holds the added nodes of its solve too: the cache is the tokens' graph.
    // A graph without its candidate pools (edited, or forbidden edges removed) is rebuilt too:
    // updateGraph needs the pools to update rather than recompute (model.h).
    base_.tokens.resize(static_cast<std::size_t>(tokens_));
    if (!base_.patches.empty()) base_.patches.resize(static_cast<std::size_t>(tokens_));
    base_ = buildGraph(std::move(base_.tokens), base_.kind, image_, options_.model);
  }
}

LatticeResult LatticeSolver::solve(const LatticeConstraints& constraints, const JobContext& ctx,
                                   const McmcObserver& observer) const {
  LatticeResult res;
  res.image_size = image_.size();
  res.tokens = tokens_;
  checkConstraintNodes(constraints, tokens_);
  const auto t0 = std::chrono::steady_clock::now();
  ctx.setStage("lattice graph");
  // The cached graph, copied, updated where the edits touch it (updateGraph).
  res.graph = base_;
  std::vector<cv::Point2d> oldCentres;
  const std::vector<int> changed = applyTokenEdits(res.graph.tokens, constraints, &oldCentres);
  updateGraph(res.graph, changed, oldCentres, image_, ctx.sub(0.0, 0.3));
  res.timings_ms.graph = msSince(t0);
  solveOnGraph(res, options_, constraints, observer, ctx.sub(0.3, 1.0));
  return res;
}

LatticeResult discoverLattice(const cv::Mat& image, const LatticeOptions& options,
                              const LatticeConstraints& constraints, const JobContext& ctx) {
  options.Check();
  if (image.empty()) throw InputError("image", "the image is empty");
  if (image.cols < options.min_image_side || image.rows < options.min_image_side)
    throw InputError("image", "the image is " + std::to_string(image.cols) + "x" +
                                  std::to_string(image.rows) + " pixels; lattice discovery needs at least " +
                                  std::to_string(options.min_image_side) + "x" +
                                  std::to_string(options.min_image_side));
  // "Like this one" (LatticeOptions::like_default_model): the NCC patch with a window model.
  std::shared_ptr<const WindowModel> likeModel;
  bool like = false;
  if (options.tokenizer == TokenizerKind::Ncc && options.ncc.patch.area() > 0) {
    likeModel = options.window_model;
    if (!likeModel && !options.heatmap && options.like_default_model) likeModel = detail::installedWindowModel();
    like = likeModel || options.heatmap;
  }
  // Very large images are processed downscaled; every coordinate is mapped back at the end.
  // The learned evidence works at a scale picked from the image (learned_solve_side).
  const bool learned = options.tokenizer == TokenizerKind::Learned || like;
  const double scale = learned ? static_cast<double>(options.learned_solve_side) / std::max(image.cols, image.rows)
                               : std::min(1.0, static_cast<double>(options.max_image_side) /
                                                   std::max(image.cols, image.rows));
  cv::Mat work = image;
  LatticeConstraints c = constraints;
  if (scale != 1.0) {
    cv::resize(image, work, cv::Size(), scale, scale, scale < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
    if (!learned)
      ctx.warn("image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
               "; tokenizing at " + std::to_string(work.cols) + "x" + std::to_string(work.rows));
    for (auto& q : c.added_nodes)
      for (auto& p : q) p *= scale;
    for (auto& [id, q] : c.edited_quads)
      for (auto& p : q) p *= scale;
  }
  const auto t0 = std::chrono::steady_clock::now();
  ctx.setProgress(0.0, "tokens");
  std::vector<Token> tokens;
  TokenKind kind = TokenKind::Point;
  const JobContext tokCtx = ctx.sub(0.0, 0.4);
  LatticeOptions o = options;
  double evidenceMs = 0;
  if (likeModel && !options.heatmap) {
    // The model's heatmap: tokens of the learned tokenizer, the unary of any tokenizer.
    ctx.setStage("window evidence");
    o.heatmap = std::make_shared<WindowHeatmap>(likeModel->heatmap(work, options.evidence, tokCtx));
    evidenceMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  } else if (options.window_model && !options.heatmap) {
    ctx.setStage("window evidence");
    o.heatmap = std::make_shared<WindowHeatmap>(options.window_model->heatmap(work, options.evidence, tokCtx));
    evidenceMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  } else if (options.heatmap && scale != 1.0) {
    o.heatmap = std::make_shared<WindowHeatmap>(options.heatmap->rescaled(scale));  // image -> work
  }
  switch (options.tokenizer) {
    case TokenizerKind::Learned:
      tokens = windowTokens(*o.heatmap, options.evidence);
      kind = TokenKind::Quad;
      o.model.gamma = options.evidence.gamma;
      o.model.beta = options.evidence.beta;
      break;
    case TokenizerKind::Rectangles:
      tokens = rectangleTokens(work, options.rectangles, tokCtx);
      kind = TokenKind::Quad;
      break;
    case TokenizerKind::Dots: tokens = dotTokens(work, options.dots, tokCtx); break;
    case TokenizerKind::Mser: tokens = mserTokens(work, options.mser, tokCtx); break;
    case TokenizerKind::Ncc: {
      NccTokenizerOptions no = options.ncc;  // the patch is given in image coordinates
      if (scale < 1.0 || like)
        no.patch = cv::Rect(cvRound(no.patch.x * scale), cvRound(no.patch.y * scale),
                            std::max(1, cvRound(no.patch.width * scale)), std::max(1, cvRound(no.patch.height * scale)));
      if (like) {
        no.patch &= cv::Rect(0, 0, work.cols, work.rows);
        const double heat = detail::patchHeat(*o.heatmap, cv::Rect2d(no.patch), options.evidence.shrink);
        if (heat < options.like_min_patch_heat) {
          // The model does not see the drawn box as a window (a dot, an ornament, a texture of
          // the thesis's §5.4 examples): the NCC tokens alone, at the image's own scale.
          ctx.info("the window model does not see the patch as a window (heat " + std::to_string(heat) +
                   "): NCC tokens alone (§5.4)");
          LatticeOptions thesis = options;
          thesis.window_model.reset();
          thesis.heatmap.reset();
          thesis.like_default_model = false;
          return discoverLattice(image, thesis, constraints, ctx);
        }
        tokens = detail::likeTokens(work, no, *o.heatmap, options, tokCtx);
        kind = TokenKind::Quad;
        o.model.gamma = options.evidence.gamma;
        o.model.beta = options.evidence.beta;
        break;
      }
      tokens = nccTokens(work, no, tokCtx);
      break;
    }
  }
  const double tokMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  LatticeResult res = solveLattice(std::move(tokens), kind, work, o, c, ctx.sub(0.4, learned ? 0.8 : 1.0));
  if (learned) detail::solveResiduals(res, kind, work, o, ctx.sub(0.8, 1.0));
  if (options.tokenizer == TokenizerKind::Learned && c.empty())
    for (int round = 0; round < options.bootstrap_rounds; ++round)
      if (!detail::bootstrapLike(res, work, o, ctx.sub(0.9, 1.0))) break;
  res.timings_ms.tokens = tokMs;
  res.timings_ms.evidence = evidenceMs;
  res.image_size = image.size();
  if (o.heatmap) res.heatmap = std::make_shared<WindowHeatmap>(o.heatmap->rescaled(1.0 / scale));
  if (scale != 1.0) {
    const double inv = 1.0 / scale;
    for (auto& t : res.graph.tokens) {
      for (auto& p : t.quad) p *= inv;
      t.center *= inv;
    }
    for (auto& w : res.windows)
      for (auto& p : w.quad) p *= inv;
    for (auto& w : res.detections)
      for (auto& p : w.quad) p *= inv;
  }
  ctx.setProgress(1.0, "done");
  return res;
}

LatticeResult discoverLatticeRectified(const cv::Mat& image, const geometry::Rectification& rect,
                                       const LatticeOptions& options,
                                       const LatticeConstraints& constraints, const JobContext& ctx) {
  options.Check();
  if (image.empty()) throw InputError("image", "the image is empty");
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Mat warped = geometry::warpRectified(image, rect);
  const geometry::Homography Hi = rect.H.inv();
  LatticeConstraints c = constraints;
  auto toRect = [&](std::array<cv::Point2d, 4>& q) {
    for (auto& p : q) p = geometry::mapPoint(rect.H, p);
  };
  for (auto& q : c.added_nodes) toRect(q);
  for (auto& [id, q] : c.edited_quads) toRect(q);
  LatticeOptions o = options;
  o.rectangles.tau_theta = std::min(o.rectangles.tau_theta, o.rectified_tau_theta);
  if (o.tokenizer == TokenizerKind::Ncc && o.ncc.patch.area() > 0) {
    // The patch is selected on the image: its bounding box in the rectified image.
    const cv::Rect& p = o.ncc.patch;
    std::vector<cv::Point2f> pts;
    for (const auto& q : {cv::Point2d(p.x, p.y), cv::Point2d(p.x + p.width, p.y),
                          cv::Point2d(p.x, p.y + p.height), cv::Point2d(p.x + p.width, p.y + p.height)}) {
      const cv::Point2d m = geometry::mapPoint(rect.H, q);
      pts.emplace_back(static_cast<float>(m.x), static_cast<float>(m.y));
    }
    o.ncc.patch = cv::boundingRect(pts) & cv::Rect(0, 0, warped.cols, warped.rows);
  }
  const double warpMs = msSince(t0);
  LatticeResult res = discoverLattice(warped, o, c, ctx);
  res.timings_ms.rectify += warpMs;
  res.image_size = image.size();
  res.rectification = rect;
  auto back = [&](std::array<cv::Point2d, 4>& q) {
    for (auto& p : q) p = geometry::mapPoint(Hi, p);
  };
  for (auto& t : res.graph.tokens) {
    const cv::Point2d centre = geometry::mapPoint(Hi, t.center);
    back(t.quad);
    t.center = res.graph.kind == TokenKind::Quad ? 0.25 * (t.quad[0] + t.quad[1] + t.quad[2] + t.quad[3]) : centre;
  }
  for (auto& w : res.windows) back(w.quad);
  for (auto& w : res.detections) back(w.quad);
  res.heatmap.reset();  // in rectified coordinates; the nodes are in image coordinates now
  return res;
}

nlohmann::json rectificationJson(const geometry::Rectification& r) {
  const auto a = geometry::toArray(r.H);
  auto vp = [](const cv::Vec3d& v) { return nlohmann::json::array({v[0], v[1], v[2]}); };
  return {{"H", std::vector<double>(a.begin(), a.end())},
          {"size", {r.size.width, r.size.height}},
          {"method", r.method},
          {"metric", r.metric},
          {"focal_px", r.focal_px},
          {"vanishing_points", {{"horizontal", vp(r.vp_horizontal)}, {"vertical", vp(r.vp_vertical)}}},
          {"segments", r.segments},
          {"inliers", {{"horizontal", r.inliers_horizontal}, {"vertical", r.inliers_vertical}}}};
}

nlohmann::json toJson(const LatticeResult& r) {
  nlohmann::json j;
  j["image"] = {{"width", r.image_size.width}, {"height", r.image_size.height}};
  j["rectification"] = r.rectification ? rectificationJson(*r.rectification) : nlohmann::json(nullptr);
  j["tokens"] = r.tokens;
  j["nodes"] = nlohmann::json::array();
  for (int i = 0; i < r.graph.size(); ++i)
    j["nodes"].push_back({{"id", i}, {"quad", quadJson(r.graph.tokens[static_cast<std::size_t>(i)].quad)}});
  j["edges"] = nlohmann::json::array();
  for (const auto& e : r.edges) j["edges"].push_back(edgeJson(e));
  j["lattices"] = nlohmann::json::array();
  for (const auto& l : r.lattices) j["lattices"].push_back({{"nodes", l.nodes}, {"score", l.score}});
  j["windows"] = nlohmann::json::array();
  for (const auto& w : r.windows)
    j["windows"].push_back({{"quad", quadJson(w.quad)},
                            {"node", w.node >= 0 ? nlohmann::json(w.node) : nlohmann::json(nullptr)},
                            {"inferred", w.inferred},
                            {"row", w.row},
                            {"col", w.col}});
  // Added after the first lattice.json schema (readers that do not know it ignore it): the windows of
  // every lattice, "lattice" indexing "lattices".
  j["detections"] = nlohmann::json::array();
  for (const auto& w : r.detections)
    j["detections"].push_back({{"quad", quadJson(w.quad)}, {"node", w.node}, {"lattice", w.lattice},
                               {"row", w.row}, {"col", w.col}});
  j["mcmc"] = {{"iterations", r.mcmc.iterations},
               {"accepted", r.mcmc.accepted},
               {"acceptance_rate", r.mcmc.acceptanceRate()},
               {"best_log_posterior", r.mcmc.best_log_posterior},
               {"initial_log_posterior", r.mcmc.initial_log_posterior},
               {"trace", r.mcmc.trace}};
  j["timings_ms"] = {{"rectify", r.timings_ms.rectify},
                     {"tokens", r.timings_ms.tokens},
                     {"evidence", r.timings_ms.evidence},
                     {"graph", r.timings_ms.graph},
                     {"mcmc", r.timings_ms.mcmc}};
  if (!r.message.empty()) j["message"] = r.message;
  return j;
}

cv::Mat drawOverlay(const cv::Mat& image, const LatticeResult& r) {
  cv::Mat out = toBgr8Copy(image);
  const auto& toks = r.graph.tokens;
  auto poly = [](const std::array<cv::Point2d, 4>& q) {
    std::vector<cv::Point> p;
    p.reserve(q.size());
    for (const auto& c : q) p.emplace_back(cvRound(c.x), cvRound(c.y));
    return p;
  };
  const int thin = std::max(1, std::max(out.cols, out.rows) / 800);
  for (const auto& t : toks) {
    const auto p = poly(t.quad);
    cv::polylines(out, p, true, cv::Scalar(150, 150, 150), 1, cv::LINE_AA);
  }
  std::vector<int> best;
  if (!r.lattices.empty()) best = r.lattices.front().nodes;
  auto inBest = [&](int v) { return std::binary_search(best.begin(), best.end(), v); };
  for (const auto& e : r.edges) {
    const cv::Point a(cvRound(toks[static_cast<std::size_t>(e.from)].center.x), cvRound(toks[static_cast<std::size_t>(e.from)].center.y));
    const cv::Point b(cvRound(toks[static_cast<std::size_t>(e.to)].center.x), cvRound(toks[static_cast<std::size_t>(e.to)].center.y));
    const bool b1 = inBest(e.from);
    const cv::Scalar col = !b1 ? cv::Scalar(0, 220, 220)
                               : (e.dir == Dir::Right ? cv::Scalar(0, 200, 0) : cv::Scalar(0, 0, 230));
    cv::line(out, a, b, col, b1 ? 2 * thin : thin, cv::LINE_AA);
  }
  for (const auto& w : r.windows) {
    const auto p = poly(w.quad);
    cv::polylines(out, p, true, cv::Scalar(0, 255, 0), 2 * thin, cv::LINE_AA);
  }
  return out;
}

}  // namespace fl::lattice