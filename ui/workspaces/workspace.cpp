#include "ui/workspaces/workspace.h"

#include <QLabel>
#include <QVBoxLayout>

#include "ui/documents/image_document.h"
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

ImageWorkspace::ImageWorkspace(QString id, QString title, QIcon icon, ImageDocument* doc,
                               QString placeholder, QWidget* parent)
    : Workspace(std::move(id), std::move(title), std::move(icon), doc, parent), imageDoc_(doc) {
  view_->setPlaceholderText(placeholder);
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  layout->addWidget(view_);
  auto* options = new QWidget(this);
  info_ = new QLabel(options);
  info_->setWordWrap(true);
  info_->setAlignment(Qt::AlignTop | Qt::AlignLeft);
  auto* ol = new QVBoxLayout(options);
  ol->setContentsMargins(4, 4, 4, 4);
  ol->addWidget(info_);
  ol->addStretch(1);
  setOptionsWidget(options);
  options->hide();
  connect(doc, &Document::layersChanged, this, &ImageWorkspace::updateInfo);
  connect(doc, &Document::contentReset, this, &ImageWorkspace::updateInfo);
  updateInfo();
}

void ImageWorkspace::updateInfo() {
  const Layer* l = imageDoc_->layer(QStringLiteral("image"));
  if (!l) {
    info_->setText(imageDoc_->imagePath().empty()
                       ? tr("No image. Use File ▸ Open Image… or drop an image on the window.")
                       : tr("Loading %1…").arg(QString::fromStdString(imageDoc_->imagePath().string())));
    return;
  }
  info_->setText(tr("<b>%1</b><br>%2 × %3 px<br><br>The %4 tools arrive in later versions.")
                     .arg(l->name.toHtmlEscaped())
                     .arg(l->image.width())
                     .arg(l->image.height())
                     .arg(title().toLower()));
}

}  // namespace fl::ui
