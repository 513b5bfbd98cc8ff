#pragma once
// Undoable edits of a SequenceDocument. One QUndoCommand per edit (STYLE.md).
#include <memory>

#include <QUndoCommand>

#include "engine/pipeline/mosaic_job.h"
#include "ui/commands/merge_ids.h"
#include "ui/commands/value_command.h"

namespace fl::ui {

class SequenceDocument;
struct MosaicData;

inline constexpr int kSetMosaicOptionsId = mergeId(MergeId::SetMosaicOptions);

// Includes/excludes one frame from the mosaic (a correction saved in the project).
class SetFrameIncludedCommand : public QUndoCommand {
 public:
  SetFrameIncludedCommand(SequenceDocument* doc, int index, bool included);
  void redo() override;
  void undo() override;

 private:
  SequenceDocument* doc_;
  int index_;
  bool included_;
};

// A finished mosaic job's result, applied (and undone) as one step.
class ApplyMosaicCommand : public ValueCommand<SequenceDocument, std::shared_ptr<const MosaicData>> {
 public:
  ApplyMosaicCommand(SequenceDocument* doc, std::shared_ptr<const MosaicData> mosaic);
};

// Changes the mosaic options; successive edits (spin box drags) merge into one step.
class SetMosaicOptionsCommand : public ValueCommand<SequenceDocument, fl::pipeline::MosaicJobOptions> {
 public:
  SetMosaicOptionsCommand(SequenceDocument* doc, fl::pipeline::MosaicJobOptions options);
};

}  // namespace fl::ui
