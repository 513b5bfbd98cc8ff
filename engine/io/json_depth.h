#pragma once
// Nesting limit for JSON read from user files. nlohmann::json parses iteratively but copies,
// compares and dumps recursively, so a file of "[[[[...]]]]" a few ten thousand levels deep
// overflows the stack later (found by tests/fuzz/project_fuzz). Every reader of user JSON
// calls checkJsonDepth before json::parse; no facadelab file comes near the limit.
#include <cstddef>
#include <string>
#include <string_view>

#include "engine/core/error.h"

namespace fl::io {

inline constexpr int kMaxJsonDepth = 256;

// Throws InputError(where, ...) if arrays/objects in `text` nest deeper than `maxDepth`.
// Brackets inside strings do not count. Malformed text is left to the JSON parser.
inline void checkJsonDepth(std::string_view text, const std::string& where,
                           int maxDepth = kMaxJsonDepth) {
  int depth = 0;
  bool inString = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (inString) {
      if (c == '\\') {
        ++i;
      } else if (c == '"') {
        inString = false;
      }
    } else if (c == '"') {
      inString = true;
    } else if (c == '[' || c == '{') {
      if (++depth > maxDepth) {
        throw InputError(where, "JSON nested more than " + std::to_string(maxDepth) +
                                    " levels deep (at byte " + std::to_string(i + 1) + ")");
      }
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

}  // namespace fl::io
