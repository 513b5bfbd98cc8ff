#pragma once
// A workspace: the central widget of one mode (Aerial, Sequence, Facade) — its document, its
// image view and the widget the Options dock shows while it is active.
#include <QIcon>
#include <QWidget>

class QLabel;

namespace fl::ui {

class Document;
class ImageView;

class Workspace : public QWidget {
  Q_OBJECT

 public:
  Workspace(QString id, QString title, QIcon icon, Document* doc, QWidget* parent = nullptr);

  const QString& id() const { return id_; }
  const QString& title() const { return title_; }
  const QIcon& icon() const { return icon_; }
  Document* document() const { return doc_; }
  ImageView* view() const { return view_; }
  QWidget* optionsWidget() const { return options_; }

 protected:
  void setOptionsWidget(QWidget* w) { options_ = w; }

  ImageView* view_;

 private:
  QString id_;
  QString title_;
  QIcon icon_;
  Document* doc_;
  QWidget* options_ = nullptr;
};

class SequenceDocument;
class Filmstrip;

// The Sequence workspace: the image view over a filmstrip of the frames.
class SequenceWorkspace : public Workspace {
  Q_OBJECT

 public:
  SequenceWorkspace(SequenceDocument* doc, QWidget* parent = nullptr);
  Filmstrip* filmstrip() const { return filmstrip_; }

 private:
  Filmstrip* filmstrip_;
};

class ImageDocument;

// Facade and Aerial workspaces: an image view of the input image (their tools come later).
class ImageWorkspace : public Workspace {
  Q_OBJECT

 public:
  ImageWorkspace(QString id, QString title, QIcon icon, ImageDocument* doc, QString placeholder,
                 QWidget* parent = nullptr);

 private:
  void updateInfo();
  ImageDocument* imageDoc_;
  ::QLabel* info_;
};

}  // namespace fl::ui
