#include "engine/core/error.h"

namespace fl {

namespace {
std::string compose(const std::string& where, const std::string& what) {
  return where.empty() ? what : where + ": " + what;
}
}  // namespace

Error::Error(std::string where, const std::string& what)
    : std::runtime_error(compose(where, what)), where_(std::move(where)), message_(what) {}

void require(bool ok, const char* field, const std::string& message) {
  if (!ok) throw OptionError(field, message);
}

}  // namespace fl
