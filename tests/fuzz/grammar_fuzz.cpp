// Fuzz target: the split-grammar JSON of grammar.json / the facade document (thesis §6.2):
// parse trees (ParseNode::fromJson) when the first byte is even, parse constraints
// (ParseConstraints::fromJson, `facadelab-cli parse --constraints`) when it is odd. The JSON is
// read as the callers do (checkJsonDepth, then nlohmann::json::parse).
// Invariants: an accepted tree has consistent paths ("0/1" under "0"), two children per split,
// ratios in (0, 1); rooted at "0" it survives derivationOf -> treeFromDerivation and
// toJson -> fromJson unchanged; accepted constraints survive toJson -> fromJson.
#include <functional>

#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/grammar/parser.h"
#include "engine/grammar/split_grammar.h"
#include "engine/io/json_depth.h"
#include "tests/fuzz/fuzz_common.h"

namespace gr = fl::grammar;

namespace {

bool sameTree(const gr::ParseNode& a, const gr::ParseNode& b) {
  if (a.path != b.path || a.leaf != b.leaf || a.children.size() != b.children.size()) return false;
  if (!a.leaf && (a.op != b.op || a.ratio != b.ratio || a.thickness != b.thickness)) return false;
  for (std::size_t i = 0; i < a.children.size(); ++i)
    if (!sameTree(a.children[i], b.children[i])) return false;
  return true;
}

void checkTree(const gr::ParseNode& n) {
  FUZZ_CHECK(n.leaf == n.children.empty());
  if (n.leaf) return;
  FUZZ_CHECK(n.children.size() == 2);
  FUZZ_CHECK(n.ratio > 0.0 && n.ratio < 1.0);
  for (std::size_t i = 0; i < 2; ++i) {
    FUZZ_CHECK(n.children[i].path == n.path + "/" + std::to_string(i));
    checkTree(n.children[i]);
  }
}

bool sameProduction(const gr::Production& a, const gr::Production& b) {
  return a.region == b.region && a.op == b.op && a.ratio == b.ratio && a.thickness == b.thickness;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text(fl::fuzz::bytes(data + 1, size - 1));
  nlohmann::json j;
  try {
    fl::io::checkJsonDepth(text, "fuzz");
  } catch (const fl::Error&) {
    return 0;
  }
  j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;

  if (data[0] % 2 == 0) {
    gr::ParseNode tree;
    try {
      tree = gr::ParseNode::fromJson(j, "fuzz.json: tree");
    } catch (const fl::Error&) {
      return 0;
    }
    checkTree(tree);
    FUZZ_CHECK(tree.leafCount() >= 1);
    FUZZ_CHECK(sameTree(tree, gr::ParseNode::fromJson(tree.toJson(), "written")));
    if (tree.path == "0") {
      const gr::ParseNode again = gr::treeFromDerivation(gr::derivationOf(tree));
      FUZZ_CHECK(sameTree(tree, again));
    }
    return 0;
  }
  gr::ParseConstraints c;
  try {
    c = gr::ParseConstraints::fromJson(j, "fuzz.json");
  } catch (const fl::Error&) {
    return 0;
  }
  const gr::ParseConstraints back = gr::ParseConstraints::fromJson(c.toJson(), "written");
  FUZZ_CHECK(back.leaves == c.leaves);
  FUZZ_CHECK(back.fixed.size() == c.fixed.size());
  for (std::size_t i = 0; i < c.fixed.size(); ++i)
    FUZZ_CHECK(sameProduction(back.fixed[i], c.fixed[i]));
  return 0;
}
