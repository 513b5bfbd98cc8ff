#pragma once
// Undoable edits of an AerialDocument (STYLE.md: one QUndoCommand per edit).
#include <memory>
#include <utility>

#include <QUndoCommand>

#include <opencv2/core/types.hpp>

#include "engine/aerial/planner.h"
#include "engine/aerial/road_tracer.h"
#include "engine/aerial/scene.h"
#include "ui/commands/merge_ids.h"
#include "ui/commands/value_command.h"

namespace fl::ui {

class AerialDocument;
struct AerialPlan;
struct AerialTrace;

inline constexpr int kSetAerialOptionsId = mergeId(MergeId::SetAerialOptions);

// A finished Plan Views job (guards, buckets, tours, heat map) as one step.
class SetPlanCommand : public ValueCommand<AerialDocument, std::shared_ptr<const AerialPlan>> {
 public:
  SetPlanCommand(AerialDocument* doc, std::shared_ptr<const AerialPlan> plan);
};

// A finished Correct Track job as one step.
class SetTraceCommand : public ValueCommand<AerialDocument, std::shared_ptr<const AerialTrace>> {
 public:
  SetTraceCommand(AerialDocument* doc, std::shared_ptr<const AerialTrace> trace);
};

// Planner/tracer options; successive edits (spin box steps) merge into one step.
using PlanAndTracerOptions = std::pair<fl::aerial::PlanOptions, fl::aerial::TracerOptions>;
class SetAerialOptionsCommand : public ValueCommand<AerialDocument, PlanAndTracerOptions> {
 public:
  SetAerialOptionsCommand(AerialDocument* doc, fl::aerial::PlanOptions plan,
                          fl::aerial::TracerOptions tracer);
};

// Drags one footprint vertex (the tool checked that the polygon stays simple).
class MoveFootprintVertexCommand : public QUndoCommand {
 public:
  MoveFootprintVertexCommand(AerialDocument* doc, int building, int vertex, cv::Point2d from,
                             cv::Point2d to);
  void redo() override;
  void undo() override;

 private:
  AerialDocument* doc_;
  int building_, vertex_;
  cv::Point2d from_, to_;
};

// A footprint drawn in the view, appended as one step (the tool checked that it is simple).
class AddFootprintCommand : public QUndoCommand {
 public:
  AddFootprintCommand(AerialDocument* doc, fl::aerial::Building building);
  void redo() override;
  void undo() override;

 private:
  AerialDocument* doc_;
  fl::aerial::Building building_;
  int index_ = -1;
};

}  // namespace fl::ui
