#pragma once
namespace fl::ui {
// Registers the editor's resources (icons). Needed because facadelab_ui is a static library,
// whose resource initialisers the linker may drop. Safe to call more than once.
void initResources();
}  // namespace fl::ui
