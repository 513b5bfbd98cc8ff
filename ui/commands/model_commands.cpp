#include "ui/commands/model_commands.h"

#include <QCoreApplication>

namespace fl::ui {

SetFacadeTextureCommand::SetFacadeTextureCommand(ModelDocument* doc, int building, int facade,
                                                 std::optional<FacadeTextureSource> source,
                                                 const QString& text)
    : QUndoCommand(text), doc_(doc), building_(building), facade_(facade), new_(std::move(source)) {
  if (const FacadeTextureSource* t = doc->texture(building, facade)) old_ = *t;
}

void SetFacadeTextureCommand::redo() { doc_->setTexture(building_, facade_, new_); }
void SetFacadeTextureCommand::undo() { doc_->setTexture(building_, facade_, old_); }

MoveTextureCornersCommand::MoveTextureCornersCommand(ModelDocument* doc, int building, int facade,
                                                     std::vector<cv::Point2d> corners, int drag)
    : QUndoCommand(QCoreApplication::translate("ModelCommands", "Place Facade Corners")),
      doc_(doc), building_(building), facade_(facade), drag_(drag), new_(std::move(corners)) {
  if (const FacadeTextureSource* t = doc->texture(building, facade)) old_ = t->corners;
}

void MoveTextureCornersCommand::apply(const std::vector<cv::Point2d>& corners) {
  const FacadeTextureSource* t = doc_->texture(building_, facade_);
  if (!t) return;
  FacadeTextureSource s = *t;
  s.corners = corners;
  doc_->setTexture(building_, facade_, std::move(s));
}

void MoveTextureCornersCommand::redo() { apply(new_); }
void MoveTextureCornersCommand::undo() { apply(old_); }

bool MoveTextureCornersCommand::mergeWith(const QUndoCommand* other) {
  const auto* o = static_cast<const MoveTextureCornersCommand*>(other);
  if (o->doc_ != doc_ || o->building_ != building_ || o->facade_ != facade_ || o->drag_ != drag_)
    return false;
  new_ = o->new_;
  return true;
}

}  // namespace fl::ui
