#include "ui/commands/aerial_commands.h"

#include <QCoreApplication>

#include "ui/documents/aerial_document.h"

namespace fl::ui {

namespace {
QString tr(const char* s) { return QCoreApplication::translate("AerialCommands", s); }
}  // namespace

SetPlanCommand::SetPlanCommand(AerialDocument* doc, std::shared_ptr<const AerialPlan> plan)
    : doc_(doc), new_(std::move(plan)), old_(doc->plan()) {
  setText(tr("Plan Views"));
}
void SetPlanCommand::redo() { doc_->setPlan(new_); }
void SetPlanCommand::undo() { doc_->setPlan(old_); }

SetTraceCommand::SetTraceCommand(AerialDocument* doc, std::shared_ptr<const AerialTrace> trace)
    : doc_(doc), new_(std::move(trace)), old_(doc->trace()) {
  setText(tr("Correct Track"));
}
void SetTraceCommand::redo() { doc_->setTrace(new_); }
void SetTraceCommand::undo() { doc_->setTrace(old_); }

SetAerialOptionsCommand::SetAerialOptionsCommand(AerialDocument* doc,
                                                 fl::aerial::PlanOptions plan,
                                                 fl::aerial::TracerOptions tracer)
    : doc_(doc),
      oldPlan_(doc->planOptions()),
      newPlan_(std::move(plan)),
      oldTracer_(doc->tracerOptions()),
      newTracer_(std::move(tracer)) {
  setText(tr("Change Aerial Options"));
}
void SetAerialOptionsCommand::redo() {
  doc_->setPlanOptions(newPlan_);
  doc_->setTracerOptions(newTracer_);
}
void SetAerialOptionsCommand::undo() {
  doc_->setPlanOptions(oldPlan_);
  doc_->setTracerOptions(oldTracer_);
}
bool SetAerialOptionsCommand::mergeWith(const QUndoCommand* other) {
  const auto* o = dynamic_cast<const SetAerialOptionsCommand*>(other);
  if (!o || o->doc_ != doc_) return false;
  newPlan_ = o->newPlan_;
  newTracer_ = o->newTracer_;
  return true;
}

MoveFootprintVertexCommand::MoveFootprintVertexCommand(AerialDocument* doc, int building,
                                                       int vertex, cv::Point2d from,
                                                       cv::Point2d to)
    : doc_(doc), building_(building), vertex_(vertex), from_(from), to_(to) {
  setText(tr("Move Footprint Vertex"));
}
void MoveFootprintVertexCommand::redo() { doc_->setFootprintVertex(building_, vertex_, to_); }
void MoveFootprintVertexCommand::undo() { doc_->setFootprintVertex(building_, vertex_, from_); }

AddFootprintCommand::AddFootprintCommand(AerialDocument* doc, fl::aerial::Building building)
    : doc_(doc), building_(std::move(building)) {
  setText(tr("Draw Footprint %1").arg(QString::fromStdString(building_.id)));
}
void AddFootprintCommand::redo() {
  index_ = static_cast<int>(doc_->buildings().size());
  doc_->insertBuilding(index_, building_);
}
void AddFootprintCommand::undo() { doc_->removeBuilding(index_); }

}  // namespace fl::ui
