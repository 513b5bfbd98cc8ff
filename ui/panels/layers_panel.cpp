#include "ui/panels/layers_panel.h"

#include <QHBoxLayout>
#include <QLabel>
#include <QListWidget>
#include <QSlider>
#include <QVBoxLayout>

#include "ui/documents/document.h"

namespace fl::ui {

LayersPanel::LayersPanel(QWidget* parent) : QWidget(parent) {
  list_ = new QListWidget(this);
  list_->setObjectName(QStringLiteral("layerList"));
  list_->setIconSize(QSize(32, 24));
  empty_ = new QLabel(tr("No layers yet."), this);
  empty_->setWordWrap(true);
  empty_->setEnabled(false);
  opacity_ = new QSlider(Qt::Horizontal, this);
  opacity_->setObjectName(QStringLiteral("layerOpacity"));
  opacity_->setRange(0, 100);
  opacity_->setEnabled(false);
  opacityLabel_ = new QLabel(tr("Opacity"), this);

  auto* row = new QHBoxLayout();
  row->addWidget(opacityLabel_);
  row->addWidget(opacity_, 1);
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(4, 4, 4, 4);
  layout->addWidget(list_, 1);
  layout->addWidget(empty_);
  layout->addLayout(row);

  connect(list_, &QListWidget::itemChanged, this, &LayersPanel::onItemChanged);
  connect(list_, &QListWidget::itemSelectionChanged, this, &LayersPanel::onSelectionChanged);
  connect(opacity_, &QSlider::valueChanged, this, [this](int v) {
    if (!updating_ && doc_ && !selectedKey().isEmpty()) doc_->setLayerOpacity(selectedKey(), v / 100.0);
  });
  rebuild();
}

void LayersPanel::setDocument(Document* doc) {
  if (doc_ == doc) return;
  if (doc_) disconnect(doc_, nullptr, this, nullptr);
  doc_ = doc;
  if (doc_) {
    connect(doc_, &Document::layersChanged, this, &LayersPanel::rebuild);
    connect(doc_, &Document::layerChanged, this, &LayersPanel::refresh);
  }
  rebuild();
}

void LayersPanel::rebuild() {
  const QString selected = selectedKey();
  updating_ = true;
  list_->clear();
  if (doc_) {
    const auto& layers = doc_->layers();
    for (auto it = layers.crbegin(); it != layers.crend(); ++it) {  // top first
      auto* item = new QListWidgetItem(it->name, list_);
      item->setData(Qt::UserRole, it->key);
      item->setFlags(Qt::ItemIsEnabled | Qt::ItemIsSelectable | Qt::ItemIsUserCheckable);
      item->setCheckState(it->visible ? Qt::Checked : Qt::Unchecked);
      item->setIcon(QIcon(QPixmap::fromImage(it->image.scaled(32, 24, Qt::KeepAspectRatio))));
      if (it->key == selected) item->setSelected(true);
    }
  }
  updating_ = false;
  empty_->setVisible(list_->count() == 0);
  onSelectionChanged();
}

void LayersPanel::refresh(const QString& key) {
  if (!doc_) return;
  const Layer* l = doc_->layer(key);
  if (!l) return;
  updating_ = true;
  for (int i = 0; i < list_->count(); ++i) {
    QListWidgetItem* item = list_->item(i);
    if (item->data(Qt::UserRole).toString() != key) continue;
    item->setText(l->name);
    item->setCheckState(l->visible ? Qt::Checked : Qt::Unchecked);
  }
  if (key == selectedKey()) opacity_->setValue(qRound(l->opacity * 100));
  updating_ = false;
}

void LayersPanel::onItemChanged(QListWidgetItem* item) {
  if (updating_ || !doc_) return;
  doc_->setLayerVisible(item->data(Qt::UserRole).toString(), item->checkState() == Qt::Checked);
}

QString LayersPanel::selectedKey() const {
  const auto items = list_->selectedItems();
  return items.isEmpty() ? QString() : items.front()->data(Qt::UserRole).toString();
}

void LayersPanel::onSelectionChanged() {
  const Layer* l = doc_ ? doc_->layer(selectedKey()) : nullptr;
  updating_ = true;
  opacity_->setEnabled(l != nullptr);
  opacity_->setValue(l ? qRound(l->opacity * 100) : 100);
  updating_ = false;
}

}  // namespace fl::ui
