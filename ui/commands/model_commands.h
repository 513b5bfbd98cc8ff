#pragma once
// Undoable edits of a ModelDocument: a facade's texture source (assign from a file or the
// sequence, or remove) and the 4-point placement of the facade's corners on its texture (a
// drag merges into one undo step).
#include <optional>

#include <QUndoCommand>

#include "ui/documents/model_document.h"
#include "ui/commands/merge_ids.h"

namespace fl::ui {

inline constexpr int kMoveTextureCornersId = mergeId(MergeId::MoveTextureCorners);

class SetFacadeTextureCommand : public QUndoCommand {
 public:
  SetFacadeTextureCommand(ModelDocument* doc, int building, int facade,
                          std::optional<FacadeTextureSource> source, const QString& text);
  void redo() override;
  void undo() override;

 private:
  ModelDocument* doc_;
  int building_, facade_;
  std::optional<FacadeTextureSource> new_, old_;
};

// Moves the facade's corners on its texture. Successive commands of one drag (same `drag`
// serial, same facade) merge.
class MoveTextureCornersCommand : public QUndoCommand {
 public:
  MoveTextureCornersCommand(ModelDocument* doc, int building, int facade,
                            std::vector<cv::Point2d> corners, int drag);
  void redo() override;
  void undo() override;
  int id() const override { return kMoveTextureCornersId; }
  bool mergeWith(const QUndoCommand* other) override;

 private:
  void apply(const std::vector<cv::Point2d>& corners);
  ModelDocument* doc_;
  int building_, facade_, drag_;
  std::vector<cv::Point2d> new_, old_;
};

}  // namespace fl::ui
