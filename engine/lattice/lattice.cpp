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
#include "engine/geometry/polygon.h"
#include "engine/io/json_depth.h"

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
  require(min_image_side >= 4, "min_image_side", "must be >= 4");
  require(max_image_side >= min_image_side, "max_image_side", "must be >= min_image_side");
  require(rectified_tau_theta > 0 && rectified_tau_theta < 1, "rectified_tau_theta", "must be in (0, 1)");
  evidence.Check();
  require(learned_solve_side >= 64 && learned_solve_side <= 4096, "learned_solve_side", "must be in [64, 4096] px");
  require(residual_rounds >= 0 && residual_rounds <= 8, "residual_rounds", "must be in [0, 8]");
  require(attach_min_heat > 0 && attach_min_heat <= 1, "attach_min_heat", "must be in (0, 1]");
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

// --- lattices ---------------------------------------------------------------------------------

std::vector<Lattice> extractLattices(const LatticeGraph& g, const LatticeState& s, int minNodes) {
  const int n = s.size();
  std::vector<int> comp(static_cast<std::size_t>(n), -1);
  std::vector<Lattice> out;
  std::deque<int> queue;
  for (int start = 0; start < n; ++start) {
    if (comp[static_cast<std::size_t>(start)] >= 0) continue;
    Lattice l;
    queue.push_back(start);
    comp[static_cast<std::size_t>(start)] = start;
    while (!queue.empty()) {
      const int v = queue.front();
      queue.pop_front();
      l.nodes.push_back(v);
      const std::size_t k = static_cast<std::size_t>(v);
      for (int w : {s.right[k], s.left[k], s.up[k], s.down[k]})
        if (w >= 0 && comp[static_cast<std::size_t>(w)] < 0) {
          comp[static_cast<std::size_t>(w)] = start;
          queue.push_back(w);
        }
    }
    if (static_cast<int>(l.nodes.size()) < minNodes) continue;
    std::sort(l.nodes.begin(), l.nodes.end());
    // §5.5: building lattices are ranked by their alignment with image edges (each node's
    // weakest side, Token::alignment; 1 for point tokens, so dot lattices rank by size). For
    // quads each node's alignment is weighted by sqrt(area), the window key of latticeWindows:
    // the texel is the outermost repeated unit (§5.1), and by alignment alone the lattice of a
    // facade's sashes (two per window, as well aligned) outranked the window lattice whenever
    // the nesting test below missed it (synthetic facade seed 2, MCMC seed 502: best-lattice
    // F1 0.00 -> 1.00; seeds 1-10 x 6 MCMC seeds: 2 such F1 0 cases -> 1).
    for (int v : l.nodes) {
      const Token& t = g.tokens[static_cast<std::size_t>(v)];
      l.score += t.alignment * (g.kind == TokenKind::Quad ? std::sqrt(tokenWidth(t) * tokenHeight(t)) : 1.0);
    }
    out.push_back(std::move(l));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Lattice& a, const Lattice& b) { return a.score > b.score; });
  if (g.kind != TokenKind::Quad) return out;
  // The texel is the outermost repeated unit (§5.1): the panes of every window form a lattice
  // of their own, often with stronger edges than the frames. A lattice most of whose nodes lie
  // inside the (larger) nodes of another is a sub-structure of it; the enclosing lattice ranks
  // first. "Inside": the node's centre is in a node quad of the other lattice whose area is
  // larger by at least 20%.
  auto nestedIn = [&](const Lattice& inner, const Lattice& outer) {
    int inside = 0;
    std::set<int> containers;  // the outer nodes holding an inner node's centre
    for (int v : inner.nodes) {
      const Token& tv = g.tokens[static_cast<std::size_t>(v)];
      const double av = tokenWidth(tv) * tokenHeight(tv);
      for (int w : outer.nodes) {
        const Token& tw = g.tokens[static_cast<std::size_t>(w)];
        if (tokenWidth(tw) * tokenHeight(tw) < 1.2 * av) continue;
        geom::Polygon pw;
        pw.points.assign(tw.quad.begin(), tw.quad.end());
        if (geom::contains(pw, tv.center)) {
          ++inside;
          containers.insert(w);
          break;
        }
      }
    }
    // Enclosing: at least half of the nested nodes have an enclosing node of their own (not
    // merely lie inside one: 8 quads of three windows' area held 9 of 18 windows, synthetic
    // brick seed 1, MCMC seed 201).
    if (2 * static_cast<int>(containers.size()) < static_cast<int>(inner.nodes.size())) return false;
    // One texel per texel: each enclosing node holds about one nested node, at most 1.5 on
    // average (a lattice of quads spanning two floors also encloses the windows, but two per
    // quad; a window can hold its upper and lower sash, both nodes of the sash lattice: 18 in
    // 14 windows on synthetic brick seed 1, MCMC seed 101). Counted per enclosing
    // node rather than per lattice, so that a window lattice the MCMC left in two components
    // still encloses the sash lattice (synthetic brick facade seed 1: 19 upper sashes, the
    // windows in components of 12 and 8; by whole-lattice counts neither enclosed it).
    if (2 * inside > 3 * static_cast<int>(containers.size())) return false;
    // ... and it is a lattice of windows, not of wall: its nodes are aligned with image edges
    // at least 0.7 times as well as the nested ones (a lattice of quads from a window's top to
    // the wall below the window holds one window each, but its lower side crosses bare wall:
    // synthetic facade seed 5, mean alignment 0.05 against the windows' 0.22; at 0.5 a chain of
    // such lattices nested into each other, frames 0.13 over windows 0.23, seed 7).
    auto meanAlignment = [&](const Lattice& l) {
      double a = 0.0;
      for (int v : l.nodes) a += g.tokens[static_cast<std::size_t>(v)].alignment;
      return a / static_cast<double>(l.nodes.size());
    };
    return meanAlignment(outer) >= 0.7 * meanAlignment(inner);
  };
  // Mixed lattices could nest both ways: the number of moves is bounded.
  std::size_t moves = 0;
  const std::size_t maxMoves = out.size() * out.size();
  for (std::size_t i = 0; i < out.size(); ++i)
    for (std::size_t j = i + 1; j < out.size(); ++j)
      if (moves < maxMoves && nestedIn(out[i], out[j])) {
        ++moves;
        std::rotate(out.begin() + static_cast<long>(i), out.begin() + static_cast<long>(j),
                    out.begin() + static_cast<long>(j + 1));
        j = i;  // re-check the new lattice at i against those below it
      }
  return out;
}

std::vector<Window> latticeWindows(const LatticeGraph& g, const LatticeState& s, const Lattice& l) {
  if (l.nodes.empty()) return {};
  std::map<int, std::pair<int, int>> rc;  // node -> (row, col)
  std::deque<int> queue{l.nodes.front()};
  rc[l.nodes.front()] = {0, 0};
  while (!queue.empty()) {
    const int v = queue.front();
    queue.pop_front();
    const auto [r, c] = rc[v];
    const std::size_t k = static_cast<std::size_t>(v);
    const std::pair<int, std::pair<int, int>> next[4] = {
        {s.right[k], {r, c + 1}}, {s.left[k], {r, c - 1}}, {s.up[k], {r - 1, c}}, {s.down[k], {r + 1, c}}};
    for (const auto& [w, pos] : next)
      if (w >= 0 && !rc.count(w)) {
        rc[w] = pos;
        queue.push_back(w);
      }
  }
  // Texels do not overlap (§5.1 packing, B_ovl): where two nodes of the lattice overlap (a
  // window and one of its panes reached through different paths), the larger quad (the outer
  // frame), then the better connected one, is the window.
  std::vector<int> order;
  order.reserve(rc.size());
  for (const auto& [v, p] : rc) order.push_back(v);
  auto degree = [&](int v) {
    const std::size_t k = static_cast<std::size_t>(v);
    return (s.right[k] >= 0) + (s.left[k] >= 0) + (s.up[k] >= 0) + (s.down[k] >= 0);
  };
  auto area = [&](int v) {
    const Token& t = g.tokens[static_cast<std::size_t>(v)];
    return tokenWidth(t) * tokenHeight(t);
  };
  // Larger alone is not enough: a quad spanning two floors (between the tops of two windows)
  // is larger still, but its sides cross the bare wall, so its weakest side is weak. The key
  // alignment x sqrt(area) prefers the outer frame to a pane (similar alignment, larger) and a
  // window to a spanning quad (half the alignment, at most twice the area). Measured on synth
  // facades seeds 1-10: mean F1 0.74 with area alone, 0.90 with this key.
  auto key = [&](int v) { return g.tokens[static_cast<std::size_t>(v)].alignment * std::sqrt(area(v)); };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const double ka = key(a), kb = key(b);
    if (ka != kb) return ka > kb;
    const double aa = area(a), ab = area(b);
    if (std::abs(aa - ab) > 0.05 * std::max(aa, ab)) return aa > ab;
    const int da = degree(a), db = degree(b);
    if (da != db) return da > db;
    return g.tokens[static_cast<std::size_t>(a)].score > g.tokens[static_cast<std::size_t>(b)].score;
  });
  std::vector<int> kept;
  for (int v : order) {
    bool clash = false;
    for (int k : kept)
      clash = clash || quadsOverlap(g.tokens[static_cast<std::size_t>(v)], g.tokens[static_cast<std::size_t>(k)]);
    if (clash)
      rc.erase(v);
    else
      kept.push_back(v);
  }
  // Near-regular texels vary smoothly in size (§5.1): a kept quad less than half or more than
  // twice the lattice's median area is a part of a texel (one pane of a window whose frame was
  // not tokenized) or a merger of several, not a window.
  if (g.kind == TokenKind::Quad && kept.size() >= 3) {
    std::vector<double> areas;
    areas.reserve(kept.size());
    for (int v : kept) areas.push_back(area(v));
    std::nth_element(areas.begin(), areas.begin() + static_cast<long>(areas.size() / 2), areas.end());
    const double med = areas[areas.size() / 2];
    for (int v : kept)
      if (area(v) < 0.5 * med || area(v) > 2.0 * med) rc.erase(v);
  }
  int minR = 0, minC = 0;
  for (const auto& [v, p] : rc) {
    minR = std::min(minR, p.first);
    minC = std::min(minC, p.second);
  }
  std::vector<Window> out;
  for (const auto& [v, p] : rc) {
    Window w;
    w.quad = g.tokens[static_cast<std::size_t>(v)].quad;
    w.node = v;
    w.row = p.first - minR;
    w.col = p.second - minC;
    out.push_back(w);
  }
  std::sort(out.begin(), out.end(), [](const Window& a, const Window& b) {
    return std::tie(a.row, a.col, a.node) < std::tie(b.row, b.col, b.node);
  });
  return out;
}

std::vector<Window> allLatticeWindows(const LatticeGraph& g, const LatticeState& s,
                                      const std::vector<Lattice>& lattices) {
  // Overlaps between lattices are resolved like those inside one (latticeWindows): the texel
  // is the outermost repeated unit (§5.1), so of two overlapping windows the one with the
  // larger alignment x sqrt(area) stays, whichever lattice it comes from. Keeping the windows of
  // the better-ranked lattice instead let the lattice of a facade's window panes (two per
  // window, so twice the summed alignment) hide the window lattice enclosing it (CMP: the
  // frames were tokenized and in a lattice, the panes were reported).
  std::vector<Window> all;
  for (std::size_t li = 0; li < lattices.size(); ++li)
    for (Window w : latticeWindows(g, s, lattices[li])) {
      w.lattice = static_cast<int>(li);
      all.push_back(w);
    }
  auto key = [&](const Window& w) {
    const Token& t = g.tokens[static_cast<std::size_t>(w.node)];
    return t.alignment * std::sqrt(tokenWidth(t) * tokenHeight(t));
  };
  std::vector<std::size_t> order(all.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const double ka = key(all[a]), kb = key(all[b]);
    if (ka != kb) return ka > kb;
    return all[a].lattice < all[b].lattice;
  });
  std::vector<char> keep(all.size(), 0);
  std::vector<std::size_t> kept;
  for (std::size_t i : order) {
    const Token& tw = g.tokens[static_cast<std::size_t>(all[i].node)];
    bool clash = false;
    for (std::size_t k : kept)
      if (quadsOverlap(tw, g.tokens[static_cast<std::size_t>(all[k].node)])) {
        clash = true;
        break;
      }
    if (clash) continue;
    keep[i] = 1;
    kept.push_back(i);
  }
  std::vector<Window> out;  // best lattice first, each lattice's windows row-major
  for (std::size_t i = 0; i < all.size(); ++i)
    if (keep[i]) out.push_back(all[i]);
  return out;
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

// Everything after the graph: forbidden/deleted candidates removed, start state (warm start
// or ML), MCMC with pinned edges, lattices, windows. res.graph holds the (edited) graph.
void solveOnGraph(LatticeResult& res, const LatticeOptions& options, const LatticeConstraints& constraints,
                  const McmcObserver& observer,
                  const JobContext& ctx) {
  LatticeGraph& g = res.graph;
  const int n = g.size();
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
  res.timings_ms.mcmc = msSince(t0);

  if (changed) {
    res.mcmc.best_log_posterior = logPosterior(g, res.mcmc.best);
    // The observer's last snapshot is what lands: the MAP after the overlap cut.
    if (observer)
      observer(McmcSnapshot{options.mcmc.iterations, res.mcmc.accepted, res.mcmc.best_log_posterior,
                            res.mcmc.best_log_posterior, res.mcmc.best, res.mcmc.best, res.mcmc.trace});
  }
  res.edges = stateEdges(res.mcmc.best);
  res.lattices = extractLattices(g, res.mcmc.best, options.min_lattice_nodes);
  if (!res.lattices.empty()) {
    res.windows = latticeWindows(g, res.mcmc.best, res.lattices.front());
    res.detections = allLatticeWindows(g, res.mcmc.best, res.lattices);
  } else {
    res.message = "no lattice found: no connected component has more than " +
                  std::to_string(options.min_lattice_nodes - 1) + " nodes";
  }
}

cv::Rect2d quadBox(const std::array<cv::Point2d, 4>& q) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : q) {
    x0 = std::min(x0, p.x); y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x); y1 = std::max(y1, p.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

}  // namespace

// LatticeOptions::residual_rounds: the tokenizer's tokens that no lattice holds and that
// overlap none of the accepted windows are solved again on their own graph; the lattices found
// there are appended (node ids mapped back), their windows kept where they overlap no window
// of a better-ranked lattice (B_ovl). The first solve's state and ids are untouched, so the
// editor's edits and re-solves still refer to them.
static void solveResidualLattices(LatticeResult& res, TokenKind kind, const cv::Mat& image,
                                  const LatticeOptions& options, const JobContext& ctx);

// A window box that covers more than a fifth of the smaller of itself and an already accepted
// box is the same window seen twice (residual lattices and row attachment must not repeat one).
static bool overlapsAny(const cv::Rect2d& b, const std::vector<cv::Rect2d>& taken) {
  for (const auto& t : taken)
    if ((b & t).area() > 0.2 * std::min(b.area(), t.area())) return true;
  return false;
}

static void attachToRows(LatticeResult& res, const LatticeOptions& options) {
  if (options.attach_min_heat >= 1.0 || res.detections.empty()) return;
  std::vector<char> used(static_cast<std::size_t>(res.graph.size()), 0);
  for (const auto& l : res.lattices)
    for (int v : l.nodes) used[static_cast<std::size_t>(v)] = 1;
  std::vector<cv::Rect2d> taken;
  for (const auto& w : res.detections) taken.push_back(quadBox(w.quad));
  const std::size_t accepted = res.detections.size();  // attach to the lattices' own windows only
  std::vector<std::pair<int, Window>> joined;             // (lattice, window)
  for (int i = 0; i < res.tokens && i < res.graph.size(); ++i) {
    const Token& t = res.graph.tokens[static_cast<std::size_t>(i)];
    if (used[static_cast<std::size_t>(i)] || t.score < options.attach_min_heat) continue;
    const cv::Rect2d b = quadBox(t.quad);
    if (overlapsAny(b, taken)) continue;
    const cv::Point2d c(b.x + 0.5 * b.width, b.y + 0.5 * b.height);
    int best = -1;
    double bestDist = 1e300;
    bool rowMatch = false;
    for (std::size_t k = 0; k < accepted; ++k) {
      const cv::Rect2d& o = taken[k];
      const double rw = b.width / o.width, rh = b.height / o.height;
      if (rw < 1 / 1.5 || rw > 1.5 || rh < 1 / 1.5 || rh > 1.5) continue;
      const cv::Point2d oc(o.x + 0.5 * o.width, o.y + 0.5 * o.height);
      const bool onRow = std::abs(oc.y - c.y) <= 0.25 * o.height;
      const bool onCol = std::abs(oc.x - c.x) <= 0.25 * o.width;
      if (!onRow && !onCol) continue;
      const double d = std::hypot(oc.x - c.x, oc.y - c.y);
      if (d < bestDist) {
        bestDist = d;
        best = static_cast<int>(k);
        rowMatch = onRow;
      }
    }
    if (best < 0) continue;
    const Window& o = res.detections[static_cast<std::size_t>(best)];
    Window w;
    w.quad = t.quad;
    w.node = i;
    w.lattice = o.lattice;
    w.row = o.row;
    w.col = o.col;
    if (rowMatch)
      w.col = o.col + (c.x > 0.5 * (o.quad[0].x + o.quad[2].x) ? 1 : 0);  // beside it on its row
    else
      w.row = o.row + (c.y > 0.5 * (o.quad[0].y + o.quad[2].y) ? 1 : 0);
    joined.emplace_back(o.lattice, w);
    taken.push_back(b);
  }
  for (auto& [li, w] : joined) {
    auto& nodes = res.lattices[static_cast<std::size_t>(li)].nodes;
    nodes.insert(std::upper_bound(nodes.begin(), nodes.end(), w.node), w.node);
    if (li == 0) res.windows.push_back(w);
    res.detections.push_back(w);
  }
}

static void solveResiduals(LatticeResult& res, TokenKind kind, const cv::Mat& image, const LatticeOptions& options,
                           const JobContext& ctx) {
  solveResidualLattices(res, kind, image, options, ctx);
  attachToRows(res, options);
}

static void solveResidualLattices(LatticeResult& res, TokenKind kind, const cv::Mat& image,
                                  const LatticeOptions& options, const JobContext& ctx) {
  for (int round = 0; round < options.residual_rounds; ++round) {
    std::vector<char> used(static_cast<std::size_t>(res.graph.size()), 0);
    for (const auto& l : res.lattices)
      for (int v : l.nodes) used[static_cast<std::size_t>(v)] = 1;
    std::vector<cv::Rect2d> taken;
    for (const auto& w : res.detections) taken.push_back(quadBox(w.quad));
    std::vector<Token> rest;
    std::vector<int> ids;
    for (int i = 0; i < res.tokens && i < res.graph.size(); ++i) {
      if (used[static_cast<std::size_t>(i)]) continue;
      const cv::Rect2d b = quadBox(res.graph.tokens[static_cast<std::size_t>(i)].quad);
      if (overlapsAny(b, taken)) continue;
      rest.push_back(res.graph.tokens[static_cast<std::size_t>(i)]);
      ids.push_back(i);
    }
    if (static_cast<int>(rest.size()) < options.min_lattice_nodes) return;
    ctx.throwIfCancelled();
    const LatticeResult sub = solveLattice(std::move(rest), kind, image, options, {}, ctx.sub(0.0, 1.0));
    res.timings_ms.graph += sub.timings_ms.graph;
    res.timings_ms.mcmc += sub.timings_ms.mcmc;
    if (sub.lattices.empty()) return;
    const int offset = static_cast<int>(res.lattices.size());
    for (const auto& l : sub.lattices) {
      Lattice m;
      m.score = l.score;
      for (int v : l.nodes) m.nodes.push_back(ids[static_cast<std::size_t>(v)]);
      std::sort(m.nodes.begin(), m.nodes.end());
      res.lattices.push_back(std::move(m));
    }
    std::vector<char> inLattice(static_cast<std::size_t>(sub.graph.size()), 0);
    for (const auto& l : sub.lattices)
      for (int v : l.nodes) inLattice[static_cast<std::size_t>(v)] = 1;
    for (const auto& e : sub.edges)
      if (inLattice[static_cast<std::size_t>(e.from)] && inLattice[static_cast<std::size_t>(e.to)])
        res.edges.push_back({ids[static_cast<std::size_t>(e.from)], ids[static_cast<std::size_t>(e.to)], e.dir});
    for (Window w : sub.detections) {
      const cv::Rect2d b = quadBox(w.quad);
      if (overlapsAny(b, taken)) continue;
      if (w.node >= 0) w.node = ids[static_cast<std::size_t>(w.node)];
      w.lattice += offset;
      res.detections.push_back(w);
      taken.push_back(b);
    }
    if (res.windows.empty() && !res.detections.empty()) {
      // The first solve found no lattice: the best lattice is the first residual one.
      for (const auto& w : res.detections)
        if (w.lattice == 0) res.windows.push_back(w);
      res.message.clear();
    }
  }
}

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
  // Very large images are processed downscaled; every coordinate is mapped back at the end.
  // The learned evidence works at a scale picked from the image (learned_solve_side).
  const bool learned = options.tokenizer == TokenizerKind::Learned;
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
  if (options.window_model && !options.heatmap) {
    // The model's heatmap: tokens of the learned tokenizer, the unary of any tokenizer.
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
      if (scale < 1.0)
        no.patch = cv::Rect(cvRound(no.patch.x * scale), cvRound(no.patch.y * scale),
                            std::max(1, cvRound(no.patch.width * scale)), std::max(1, cvRound(no.patch.height * scale)));
      tokens = nccTokens(work, no, tokCtx);
      break;
    }
  }
  const double tokMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  LatticeResult res = solveLattice(std::move(tokens), kind, work, o, c, ctx.sub(0.4, learned ? 0.8 : 1.0));
  if (learned) solveResiduals(res, kind, work, o, ctx.sub(0.8, 1.0));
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

LatticeResult discoverLatticeRectified(const cv::Mat& image, const geom::Rectification& rect,
                                       const LatticeOptions& options,
                                       const LatticeConstraints& constraints, const JobContext& ctx) {
  options.Check();
  if (image.empty()) throw InputError("image", "the image is empty");
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Mat warped = geom::warpRectified(image, rect);
  const geom::Homography Hi = rect.H.inv();
  LatticeConstraints c = constraints;
  auto toRect = [&](std::array<cv::Point2d, 4>& q) {
    for (auto& p : q) p = geom::mapPoint(rect.H, p);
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
      const cv::Point2d m = geom::mapPoint(rect.H, q);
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
    for (auto& p : q) p = geom::mapPoint(Hi, p);
  };
  for (auto& t : res.graph.tokens) {
    const cv::Point2d centre = geom::mapPoint(Hi, t.center);
    back(t.quad);
    t.center = res.graph.kind == TokenKind::Quad ? 0.25 * (t.quad[0] + t.quad[1] + t.quad[2] + t.quad[3]) : centre;
  }
  for (auto& w : res.windows) back(w.quad);
  for (auto& w : res.detections) back(w.quad);
  res.heatmap.reset();  // in rectified coordinates; the nodes are in image coordinates now
  return res;
}

nlohmann::json rectificationJson(const geom::Rectification& r) {
  const auto a = geom::toArray(r.H);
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
  cv::Mat out;
  if (image.channels() == 1)
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  else if (image.channels() == 4)
    cv::cvtColor(image, out, cv::COLOR_BGRA2BGR);
  else
    out = image.clone();
  if (out.depth() != CV_8U) out.convertTo(out, CV_8U);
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
