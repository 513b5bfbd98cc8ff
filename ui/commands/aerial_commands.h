#pragma once
// Undoable edits of an AerialDocument (STYLE.md: one QUndoCommand per edit).
#include <memory>

#include <QUndoCommand>

#include <opencv2/core/types.hpp>

#include "engine/aerial/planner.h"
#include "engine/aerial/road_tracer.h"
#include "engine/aerial/scene.h"
#include "ui/commands/merge_ids.h"

namespace fl::ui {

class AerialDocument;
struct AerialPlan;
struct AerialTrace;

inline constexpr int kSetAerialOptionsId = mergeId(MergeId::SetAerialOptions);

// A finished Plan Views job (guards, buckets, tours, heat map) as one step.
class SetPlanCommand : public QUndoCommand {
 public:
  SetPlanCommand(AerialDocument* doc, std::shared_ptr<const AerialPlan> plan);
  void redo() override;
  void undo() override;

 private:
  AerialDocument* doc_;
  std::shared_ptr<const AerialPlan> new_, old_;
};

// A finished Correct Track job as one step.
class SetTraceCommand : public QUndoCommand {
 public:
  SetTraceCommand(AerialDocument* doc, std::shared_ptr<const AerialTrace> trace);
  void redo() override;
  void undo() override;

 private:
  AerialDocument* doc_;
  std::shared_ptr<const AerialTrace> new_, old_;
};

// Planner/tracer options; successive edits (spin box steps) merge into one step.
class SetAerialOptionsCommand : public QUndoCommand {
 public:
  SetAerialOptionsCommand(AerialDocument* doc, fl::aerial::PlanOptions plan,
                          fl::aerial::TracerOptions tracer);
  void redo() override;
  void undo() override;
  int id() const override { return kSetAerialOptionsId; }
  bool mergeWith(const QUndoCommand* other) override;

 private:
  AerialDocument* doc_;
  fl::aerial::PlanOptions oldPlan_, newPlan_;
  fl::aerial::TracerOptions oldTracer_, newTracer_;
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
