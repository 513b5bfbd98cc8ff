#include "ui/workspaces/workspace.h"

#include "ui/views/image_view.h"

namespace fl::ui {

Workspace::Workspace(QString id, QString title, QIcon icon, Document* doc, QWidget* parent)
    : QWidget(parent),
      view_(new ImageView(this)),
      id_(std::move(id)),
      title_(std::move(title)),
      icon_(std::move(icon)),
      doc_(doc) {
  setObjectName(id_ + QStringLiteral("Workspace"));
  view_->setObjectName(id_ + QStringLiteral("View"));
  view_->setDocument(doc);
}

}  // namespace fl::ui
