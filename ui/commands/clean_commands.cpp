#include "ui/commands/clean_commands.h"

#include <QCoreApplication>

#include "ui/documents/sequence_document.h"

namespace fl::ui {

SetCleanOptionsCommand::SetCleanOptionsCommand(SequenceDocument* doc,
                                               fl::pipeline::CleanJobOptions options)
    : ValueCommand(
          doc, doc->cleanOptions(), std::move(options),
          [](SequenceDocument* d, const fl::pipeline::CleanJobOptions& o) { d->setCleanOptions(o); },
          QCoreApplication::translate("fl::ui", "Clean options"), kSetCleanOptionsId) {}

// The mosaic first: the clean layers are drawn over it.
ApplyCleanCommand::ApplyCleanCommand(SequenceDocument* doc, std::shared_ptr<const MosaicData> mosaic,
                                     std::shared_ptr<const CleanData> clean)
    : ValueCommand(
          doc, {doc->mosaic(), doc->clean()}, {std::move(mosaic), std::move(clean)},
          [](SequenceDocument* d, const MosaicAndClean& v) {
            d->setMosaic(v.first);
            d->setClean(v.second);
          },
          QCoreApplication::translate("fl::ui", "Clean")) {}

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
