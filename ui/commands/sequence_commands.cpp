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
    : ValueCommand(
          doc, doc->mosaic(), std::move(mosaic),
          [](SequenceDocument* d, const std::shared_ptr<const MosaicData>& m) { d->setMosaic(m); },
          QCoreApplication::translate("fl::ui", "Mosaic")) {}

SetMosaicOptionsCommand::SetMosaicOptionsCommand(SequenceDocument* doc,
                                                 fl::pipeline::MosaicJobOptions options)
    : ValueCommand(
          doc, doc->mosaicOptions(), std::move(options),
          [](SequenceDocument* d, const fl::pipeline::MosaicJobOptions& o) { d->setMosaicOptions(o); },
          QCoreApplication::translate("fl::ui", "Mosaic options"), kSetMosaicOptionsId) {}

}  // namespace fl::ui
