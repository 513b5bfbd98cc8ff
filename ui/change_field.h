#pragma once
// The setters of view state (what an overlay draws, which layers a document shows) change a
// field and then say so (a repaint, a signal); doing that only when the value really changed
// keeps hover moves from repainting for nothing.
#include <utility>

namespace fl::ui {

// Sets `field` to `value`; true when it changed.
template <class T, class V>
bool changeField(T& field, V&& value) {
  if (field == value) return false;
  field = std::forward<V>(value);
  return true;
}

}  // namespace fl::ui
