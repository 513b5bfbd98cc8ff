#include "ui/commands/aerial_commands.h"

#include <QCoreApplication>

#include "ui/documents/aerial_document.h"

namespace fl::ui {

namespace {
QString tr(const char* s) { return QCoreApplication::translate("AerialCommands", s); }
}  // namespace

SetPlanCommand::SetPlanCommand(AerialDocument* doc, std::shared_ptr<const AerialPlan> plan)
    : ValueCommand(
          doc, doc->plan(), std::move(plan),
          [](AerialDocument* d, const std::shared_ptr<const AerialPlan>& p) { d->setPlan(p); },
          tr("Plan Views")) {}

SetTraceCommand::SetTraceCommand(AerialDocument* doc, std::shared_ptr<const AerialTrace> trace)
    : ValueCommand(
          doc, doc->trace(), std::move(trace),
          [](AerialDocument* d, const std::shared_ptr<const AerialTrace>& t) { d->setTrace(t); },
          tr("Correct Track")) {}

SetAerialOptionsCommand::SetAerialOptionsCommand(AerialDocument* doc,
                                                 fl::aerial::PlanOptions plan,
                                                 fl::aerial::TracerOptions tracer)
    : ValueCommand(
          doc, {doc->planOptions(), doc->tracerOptions()}, {std::move(plan), std::move(tracer)},
          [](AerialDocument* d, const PlanAndTracerOptions& o) {
            d->setPlanOptions(o.first);
            d->setTracerOptions(o.second);
          },
          tr("Change Aerial Options"), kSetAerialOptionsId) {}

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
