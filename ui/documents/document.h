#pragma once
// Base of the workspace documents (Tiled's model, STYLE.md): a document owns its QUndoStack,
// holds the layers its view draws and emits typed change signals. While a job that will
// write the document runs, the document is locked: views and panels refuse edits and the
// window disables undo/redo (Krita/Meshroom).
#include <QList>
#include <QObject>
#include <QString>
#include <QUndoStack>

#include "ui/documents/layer.h"

namespace fl::io {
struct Project;
}

namespace fl::ui {

class Document : public QObject {
  Q_OBJECT

 public:
  explicit Document(QString workspace, QObject* parent = nullptr);
  ~Document() override;

  const QString& workspace() const { return workspace_; }
  QUndoStack* undoStack() const { return undoStack_; }

  // Layers sorted by z (bottom first).
  const QList<Layer>& layers() const { return layers_; }
  const Layer* layer(const QString& key) const;
  // Inserts or replaces the layer with `layer.key`. When `keepViewState`, an existing layer's
  // visibility and opacity survive (a new mosaic keeps the user's toggles).
  void setLayer(Layer layer, bool keepViewState = true);
  void removeLayer(const QString& key);
  // View state, not undoable (like Photoshop's eye icon).
  void setLayerVisible(const QString& key, bool visible);
  void setLayerOpacity(const QString& key, double opacity);

  bool isLocked() const { return locked_; }
  void setLocked(bool locked);

  // Project (de)serialisation of this workspace's inputs, options and corrections.
  virtual void writeTo(fl::io::Project& project) const = 0;
  virtual void readFrom(const fl::io::Project& project) = 0;
  // Back to an empty document (File > New); clears the undo stack.
  virtual void clear() = 0;

 Q_SIGNALS:
  void layersChanged();                 // a layer was added or removed
  void layerChanged(const QString& key);  // image, transform, visibility or opacity changed
  void lockedChanged(bool locked);
  // Content changed outside the undo stack (a new input was opened): the project is modified.
  void contentReset();

 protected:
  void clearLayers();

 private:
  QString workspace_;
  QUndoStack* undoStack_;
  QList<Layer> layers_;
  bool locked_ = false;
};

}  // namespace fl::ui
