#include "ui/commands/clean_commands.h"

#include <QCoreApplication>

#include "ui/documents/sequence_document.h"

namespace fl::ui {

SetCleanOptionsCommand::SetCleanOptionsCommand(SequenceDocument* doc,
                                               fl::pipeline::CleanJobOptions options)
    : doc_(doc), old_(doc->cleanOptions()), new_(std::move(options)) {
  setText(QCoreApplication::translate("fl::ui", "Clean options"));
}

void SetCleanOptionsCommand::redo() { doc_->setCleanOptions(new_); }
void SetCleanOptionsCommand::undo() { doc_->setCleanOptions(old_); }

bool SetCleanOptionsCommand::mergeWith(const QUndoCommand* other) {
  const auto* o = static_cast<const SetCleanOptionsCommand*>(other);
  if (o->doc_ != doc_) return false;
  new_ = o->new_;
  return true;
}

ApplyCleanCommand::ApplyCleanCommand(SequenceDocument* doc, std::shared_ptr<const MosaicData> mosaic,
                                     std::shared_ptr<const CleanData> clean)
    : doc_(doc),
      newMosaic_(std::move(mosaic)),
      oldMosaic_(doc->mosaic()),
      newClean_(std::move(clean)),
      oldClean_(doc->clean()) {
  setText(QCoreApplication::translate("fl::ui", "Clean"));
}

void ApplyCleanCommand::redo() {
  doc_->setMosaic(newMosaic_);
  doc_->setClean(newClean_);
}

void ApplyCleanCommand::undo() {
  doc_->setMosaic(oldMosaic_);
  doc_->setClean(oldClean_);
}

MaskStrokeCommand::MaskStrokeCommand(SequenceDocument* doc, const cv::Rect& rect, cv::Mat before,
                                     bool createdEdit, bool erase)
    : doc_(doc), rect_(rect), before_(std::move(before)), created_(createdEdit) {
  setText(erase ? QCoreApplication::translate("fl::ui", "Erase from Ω")
                : QCoreApplication::translate("fl::ui", "Paint Ω"));
  after_ = doc->maskEdit()(rect_).clone();
  if (created_) full_ = doc->maskEdit().clone();
}

void MaskStrokeCommand::redo() {
  if (firstRedo_) {  // the stroke is already in the document (painted live)
    firstRedo_ = false;
    return;
  }
  if (created_) doc_->setMaskEdit(full_.clone());
  else doc_->setMaskEditRect(rect_, after_);
}

void MaskStrokeCommand::undo() {
  if (created_) doc_->setMaskEdit({});
  else doc_->setMaskEditRect(rect_, before_);
}

SetMaskEditCommand::SetMaskEditCommand(SequenceDocument* doc, cv::Mat mask, const QString& text,
                                       double threshold)
    : doc_(doc),
      old_(doc->maskEdit().clone()),
      new_(std::move(mask)),
      oldThreshold_(doc->maskEditThreshold()),
      newThreshold_(threshold) {
  setText(text);
}

void SetMaskEditCommand::redo() { doc_->setMaskEdit(new_.clone(), newThreshold_); }
void SetMaskEditCommand::undo() { doc_->setMaskEdit(old_.clone(), oldThreshold_); }

}  // namespace fl::ui
