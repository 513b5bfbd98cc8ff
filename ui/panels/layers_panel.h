#pragma once
// Layers of the active document: a checkbox per layer (top layer first) and the selected
// layer's opacity.
#include <QPointer>
#include <QWidget>

class QListWidget;
class QListWidgetItem;
class QSlider;
class QLabel;

namespace fl::ui {

class Document;

class LayersPanel : public QWidget {
  Q_OBJECT

 public:
  explicit LayersPanel(QWidget* parent = nullptr);
  void setDocument(Document* doc);
  QListWidget* list() const { return list_; }
  QSlider* opacitySlider() const { return opacity_; }

 private:
  void rebuild();
  void refresh(const QString& key);
  void onItemChanged(QListWidgetItem* item);
  void onSelectionChanged();
  QString selectedKey() const;

  QPointer<Document> doc_;
  QListWidget* list_;
  QSlider* opacity_;
  QLabel* opacityLabel_;
  QLabel* empty_;
  bool updating_ = false;
};

}  // namespace fl::ui
