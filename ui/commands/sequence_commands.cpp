#include "ui/commands/sequence_commands.h"

#include <QCoreApplication>

#include "ui/documents/sequence_document.h"

namespace fl::ui {

SetFrameIncludedCommand::SetFrameIncludedCommand(SequenceDocument* doc, int index, bool included)
    : doc_(doc), index_(index), included_(included) {
  const QString name = doc->frame(index).name;
  setText(included ? QCoreApplication::translate("fl::ui", "Include %1").arg(name)
                   : QCoreApplication::translate("fl::ui", "Exclude %1").arg(name));
}

void SetFrameIncludedCommand::redo() { doc_->setFrameIncluded(index_, included_); }
void SetFrameIncludedCommand::undo() { doc_->setFrameIncluded(index_, !included_); }

ApplyMosaicCommand::ApplyMosaicCommand(SequenceDocument* doc, std::shared_ptr<const MosaicData> mosaic)
    : doc_(doc), new_(std::move(mosaic)), old_(doc->mosaic()) {
  setText(QCoreApplication::translate("fl::ui", "Mosaic"));
}

void ApplyMosaicCommand::redo() { doc_->setMosaic(new_); }
void ApplyMosaicCommand::undo() { doc_->setMosaic(old_); }

SetMosaicOptionsCommand::SetMosaicOptionsCommand(SequenceDocument* doc,
                                                 fl::pipeline::MosaicJobOptions options)
    : doc_(doc), old_(doc->mosaicOptions()), new_(std::move(options)) {
  setText(QCoreApplication::translate("fl::ui", "Mosaic options"));
}

void SetMosaicOptionsCommand::redo() { doc_->setMosaicOptions(new_); }
void SetMosaicOptionsCommand::undo() { doc_->setMosaicOptions(old_); }

bool SetMosaicOptionsCommand::mergeWith(const QUndoCommand* other) {
  const auto* o = static_cast<const SetMosaicOptionsCommand*>(other);
  if (o->doc_ != doc_) return false;
  new_ = o->new_;
  return true;
}

}  // namespace fl::ui
