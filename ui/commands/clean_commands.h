#pragma once
// Undoable edits of the Sequence workspace's clean step: the clean options, a finished clean
// job's result, and the mask brush's edits of Ω (one stroke = one step). STYLE.md: one
// QUndoCommand per edit, drags merge.
#include <memory>
#include <utility>

#include <QUndoCommand>

#include <opencv2/core/mat.hpp>

#include "engine/pipeline/clean_job.h"
#include "ui/commands/merge_ids.h"
#include "ui/commands/value_command.h"

namespace fl::ui {

class SequenceDocument;
struct CleanData;
struct MosaicData;

inline constexpr int kSetCleanOptionsId = mergeId(MergeId::SetCleanOptions);

// Changes the clean options; successive edits (spin box drags) merge into one step.
class SetCleanOptionsCommand : public ValueCommand<SequenceDocument, fl::pipeline::CleanJobOptions> {
 public:
  SetCleanOptionsCommand(SequenceDocument* doc, fl::pipeline::CleanJobOptions options);
};

// A finished clean job: its mosaic (median, MAD, Ω) and its clean layers, as one step.
using MosaicAndClean = std::pair<std::shared_ptr<const MosaicData>, std::shared_ptr<const CleanData>>;
class ApplyCleanCommand : public ValueCommand<SequenceDocument, MosaicAndClean> {
 public:
  ApplyCleanCommand(SequenceDocument* doc, std::shared_ptr<const MosaicData> mosaic,
                    std::shared_ptr<const CleanData> clean);
};

// One brush stroke on Ω. The stroke was painted live into the document; this records the
// painted rectangle before and after. The first stroke also creates the edit (it started as
// a copy of the MAD / last clean Ω): undoing it removes the edit again.
class MaskStrokeCommand : public QUndoCommand {
 public:
  // `before` is the rectangle's content before the stroke; `createdEdit` when there was no
  // edit before it. The document holds the "after" state when this is constructed.
  MaskStrokeCommand(SequenceDocument* doc, const cv::Rect& rect, cv::Mat before, bool createdEdit,
                    bool erase);
  void redo() override;
  void undo() override;

 private:
  SequenceDocument* doc_;
  cv::Rect rect_;
  cv::Mat before_, after_;
  cv::Mat full_;  // the whole edit after the stroke, when this stroke created it
  bool created_;
  bool firstRedo_ = true;
};

// Replaces the edit by the given mask (empty = back to the MAD mask), e.g. "Reset Ω".
class SetMaskEditCommand : public QUndoCommand {
 public:
  // `threshold`: the MAD threshold the mask was made at (0 = painted or reset).
  SetMaskEditCommand(SequenceDocument* doc, cv::Mat mask, const QString& text, double threshold = 0.0);
  void redo() override;
  void undo() override;

 private:
  SequenceDocument* doc_;
  cv::Mat old_, new_;
  double oldThreshold_, newThreshold_;
};

}  // namespace fl::ui
