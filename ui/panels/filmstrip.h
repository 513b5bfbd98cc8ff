#pragma once
// The frames of a SequenceDocument as a horizontal strip of thumbnails. The checkbox of a
// frame includes/excludes it from the mosaic (an undoable command); clicking shows the frame.
#include <QAbstractListModel>
#include <QListView>
#include <QPointer>

namespace fl::ui {

class SequenceDocument;

class FrameListModel : public QAbstractListModel {
  Q_OBJECT

 public:
  explicit FrameListModel(SequenceDocument* doc, QObject* parent = nullptr);
  int rowCount(const QModelIndex& parent = {}) const override;
  QVariant data(const QModelIndex& index, int role) const override;
  // Check state changes become SetFrameIncludedCommands on the document's stack.
  bool setData(const QModelIndex& index, const QVariant& value, int role) override;
  Qt::ItemFlags flags(const QModelIndex& index) const override;

 private:
  QPointer<SequenceDocument> doc_;
};

class Filmstrip : public QListView {
  Q_OBJECT

 public:
  explicit Filmstrip(SequenceDocument* doc, QWidget* parent = nullptr);
  FrameListModel* frameModel() const { return model_; }

 private:
  SequenceDocument* doc_;
  FrameListModel* model_;
};

}  // namespace fl::ui
