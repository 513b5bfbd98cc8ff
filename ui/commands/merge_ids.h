#pragma once
// The merge ids (QUndoCommand::id()) of every command that merges successive edits into one undo
// step (a spin box scrolled, a corner dragged), in one enum so no two kinds of command can share
// one: QUndoStack merges two commands whenever their ids are equal, and the Sequence document's
// stack holds mosaic and clean edits side by side (each document used to number its own).
// Commands that never merge return -1 (QUndoCommand's default) and are not listed.
namespace fl::ui {

enum class MergeId : int {
  SetMosaicOptions = 1001,
  SetCleanOptions,
  SetAerialOptions,
  MoveTextureCorners,
  FacadeLattice,
  FacadeGrammar,
  FacadeOptions,
  FacadeSemantics,
};

constexpr int mergeId(MergeId id) { return static_cast<int>(id); }

}  // namespace fl::ui
