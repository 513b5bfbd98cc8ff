#include "engine/grammar/split_grammar.h"

#include <deque>
#include <functional>

#include "engine/core/error.h"

namespace fl::grammar {

std::string toString(SplitOp op) { return op == SplitOp::HSplit ? "hsplit" : "vsplit"; }

SplitOp splitOpFromString(const std::string& s, const std::string& where) {
  if (s == "hsplit") return SplitOp::HSplit;
  if (s == "vsplit") return SplitOp::VSplit;
  throw InputError(where, "op must be \"hsplit\" or \"vsplit\", not \"" + s + "\"");
}

namespace {

double number(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number()) throw InputError(where, std::string("needs a number \"") + key + "\"");
  return j[key].get<double>();
}

void checkAttributes(double ratio, double thickness, const std::string& where) {
  if (!(ratio > 0.0 && ratio < 1.0)) throw InputError(where, "ratio must be in (0, 1)");
  if (!(thickness >= 0.0 && thickness < 0.5)) throw InputError(where, "thickness must be in [0, 0.5)");
}

ParseNode* findNode(ParseNode& n, const std::string& path) {
  if (n.path == path) return &n;
  for (auto& c : n.children)
    if (path.rfind(c.path, 0) == 0)
      if (ParseNode* f = findNode(c, path)) return f;
  return nullptr;
}

}  // namespace

nlohmann::json Production::toJson() const {
  return {{"region", region}, {"op", toString(op)}, {"ratio", ratio}, {"thickness", thickness}};
}

Production Production::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where, "must be an object");
  Production p;
  if (!j.contains("region") || !j["region"].is_string()) throw InputError(where, "needs a string \"region\"");
  p.region = j["region"].get<std::string>();
  if (!j.contains("op") || !j["op"].is_string()) throw InputError(where, "needs \"op\"");
  p.op = splitOpFromString(j["op"].get<std::string>(), where + ".op");
  p.ratio = number(j, "ratio", where);
  p.thickness = j.contains("thickness") ? number(j, "thickness", where) : 0.0;
  checkAttributes(p.ratio, p.thickness, where);
  return p;
}

int ParseNode::leafCount() const {
  if (leaf) return 1;
  int n = 0;
  for (const auto& c : children) n += c.leafCount();
  return n;
}

nlohmann::json ParseNode::toJson() const {
  nlohmann::json j{{"region", path}, {"rule", leaf ? "leaf" : toString(op)}};
  if (!leaf) {
    j["ratio"] = ratio;
    j["thickness"] = thickness;
    j["children"] = nlohmann::json::array();
    for (const auto& c : children) j["children"].push_back(c.toJson());
  }
  return j;
}

ParseNode ParseNode::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object() || !j.contains("rule") || !j["rule"].is_string())
    throw InputError(where, "a parse node needs \"rule\"");
  ParseNode n;
  if (j.contains("region") && j["region"].is_string()) n.path = j["region"].get<std::string>();
  const std::string rule = j["rule"].get<std::string>();
  if (rule == "leaf") return n;
  n.leaf = false;
  n.op = splitOpFromString(rule, where + ".rule");
  n.ratio = number(j, "ratio", where);
  n.thickness = j.contains("thickness") ? number(j, "thickness", where) : 0.0;
  checkAttributes(n.ratio, n.thickness, where);
  if (!j.contains("children") || !j["children"].is_array() || j["children"].size() != 2)
    throw InputError(where, "a split needs two \"children\"");
  for (int i = 0; i < 2; ++i) {
    ParseNode c = fromJson(j["children"][static_cast<std::size_t>(i)], where + ".children[" + std::to_string(i) + "]");
    c.path = n.path + "/" + std::to_string(i);
    n.children.push_back(std::move(c));
  }
  // Re-root the children's paths (fromJson of a child may have read other paths).
  std::function<void(ParseNode&)> fix = [&](ParseNode& p) {
    for (std::size_t i = 0; i < p.children.size(); ++i) {
      p.children[i].path = p.path + "/" + std::to_string(i);
      fix(p.children[i]);
    }
  };
  fix(n);
  return n;
}

ParseNode treeFromDerivation(const std::vector<Production>& derivation) {
  ParseNode root;
  for (std::size_t i = 0; i < derivation.size(); ++i) {
    const Production& p = derivation[i];
    const std::string where = "derivation[" + std::to_string(i) + "]";
    ParseNode* n = findNode(root, p.region);
    if (!n) throw InputError(where, "region \"" + p.region + "\" does not exist at this step");
    if (!n->leaf) throw InputError(where, "region \"" + p.region + "\" is already split");
    checkAttributes(p.ratio, p.thickness, where);
    n->leaf = false;
    n->op = p.op;
    n->ratio = p.ratio;
    n->thickness = p.thickness;
    n->children.resize(2);
    for (int c = 0; c < 2; ++c) n->children[static_cast<std::size_t>(c)].path = p.region + "/" + std::to_string(c);
  }
  return root;
}

std::vector<Production> derivationOf(const ParseNode& tree) {
  std::vector<Production> out;
  std::deque<const ParseNode*> queue{&tree};
  while (!queue.empty()) {
    const ParseNode* n = queue.front();
    queue.pop_front();
    if (n->leaf) continue;
    out.push_back({n->path, n->op, n->ratio, n->thickness});
    for (const auto& c : n->children) queue.push_back(&c);
  }
  return out;
}

void splitRegion(const cv::Rect2d& r, SplitOp op, double ratio, double thickness, cv::Rect2d& first,
                 cv::Rect2d& second) {
  if (op == SplitOp::VSplit) {
    const double hs = ratio * r.height, th = thickness * r.height;
    first = {r.x, r.y, r.width, hs - th};
    second = {r.x, r.y + hs + th, r.width, r.height - hs - th};
  } else {
    const double ws = ratio * r.width, th = thickness * r.width;
    first = {r.x, r.y, ws - th, r.height};
    second = {r.x + ws + th, r.y, r.width - ws - th, r.height};
  }
}

void applyTree(const ParseNode& tree, const cv::Rect2d& region, std::vector<cv::Rect2d>& leaves,
               std::vector<cv::Rect2d>& bars, std::vector<std::string>* barPaths,
               std::vector<std::string>* leafPaths) {
  if (tree.leaf || tree.children.size() != 2) {
    leaves.push_back(region);
    if (leafPaths) leafPaths->push_back(tree.path);
    return;
  }
  cv::Rect2d a, b;
  splitRegion(region, tree.op, tree.ratio, tree.thickness, a, b);
  if (tree.op == SplitOp::VSplit)
    bars.emplace_back(region.x, a.y + a.height, region.width, b.y - (a.y + a.height));
  else
    bars.emplace_back(a.x + a.width, region.y, b.x - (a.x + a.width), region.height);
  if (barPaths) barPaths->push_back(tree.path);
  applyTree(tree.children[0], a, leaves, bars, barPaths, leafPaths);
  applyTree(tree.children[1], b, leaves, bars, barPaths, leafPaths);
}

}  // namespace fl::grammar
