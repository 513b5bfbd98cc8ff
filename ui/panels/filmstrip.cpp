#include "ui/panels/filmstrip.h"

#include <QPainter>

#include "ui/commands/sequence_commands.h"
#include "ui/documents/sequence_document.h"

namespace fl::ui {
namespace {
constexpr int kThumbHeight = 72;
constexpr int kThumbWidth = 108;
}  // namespace

FrameListModel::FrameListModel(SequenceDocument* doc, QObject* parent)
    : QAbstractListModel(parent), doc_(doc) {
  connect(doc, &SequenceDocument::framesReset, this, [this]() {
    beginResetModel();
    endResetModel();
  });
  auto changed = [this](int row) {
    const QModelIndex i = index(row);
    Q_EMIT dataChanged(i, i);
  };
  connect(doc, &SequenceDocument::frameIncludedChanged, this, changed);
  connect(doc, &SequenceDocument::framesLoaded, this, [this]() {
    if (rowCount() > 0) Q_EMIT dataChanged(index(0), index(rowCount() - 1));
  });
  connect(doc, &SequenceDocument::lockedChanged, this, [this]() {
    if (rowCount() > 0) Q_EMIT dataChanged(index(0), index(rowCount() - 1));
  });
}

int FrameListModel::rowCount(const QModelIndex& parent) const {
  return parent.isValid() || !doc_ ? 0 : doc_->frameCount();
}

QVariant FrameListModel::data(const QModelIndex& index, int role) const {
  if (!doc_ || !index.isValid() || index.row() >= doc_->frameCount()) return {};
  const SequenceFrame& f = doc_->frame(index.row());
  switch (role) {
    case Qt::DisplayRole:
      return f.name;
    case Qt::ToolTipRole:
      return tr("%1 — %2 (uncheck to leave it out of the mosaic)")
          .arg(f.name, f.included ? tr("in the mosaic") : tr("excluded"));
    case Qt::CheckStateRole:
      return f.included ? Qt::Checked : Qt::Unchecked;
    case Qt::DecorationRole: {
      QPixmap pm(kThumbWidth, kThumbHeight);
      pm.fill(QColor(0x40, 0x42, 0x46));
      QPainter p(&pm);
      if (!f.thumbnail.isNull()) {
        const QImage t = f.thumbnail.scaled(pm.size(), Qt::KeepAspectRatio, Qt::SmoothTransformation);
        p.drawImage((pm.width() - t.width()) / 2, (pm.height() - t.height()) / 2, t);
      } else {
        p.setPen(QColor(0x90, 0x94, 0x9a));
        p.drawText(pm.rect(), Qt::AlignCenter, tr("loading…"));
      }
      if (!f.included) {  // excluded frames are crossed out
        p.fillRect(pm.rect(), QColor(0, 0, 0, 140));
        p.setPen(QPen(QColor(0xe0, 0x50, 0x50), 3));
        p.drawLine(pm.rect().topLeft(), pm.rect().bottomRight());
        p.drawLine(pm.rect().topRight(), pm.rect().bottomLeft());
      }
      return pm;
    }
    default:
      return {};
  }
}

bool FrameListModel::setData(const QModelIndex& index, const QVariant& value, int role) {
  if (!doc_ || role != Qt::CheckStateRole || !index.isValid() || doc_->isLocked()) return false;
  const bool included = value.toInt() == Qt::Checked;
  if (doc_->frame(index.row()).included == included) return false;
  doc_->undoStack()->push(new SetFrameIncludedCommand(doc_, index.row(), included));
  return true;
}

Qt::ItemFlags FrameListModel::flags(const QModelIndex& index) const {
  if (!index.isValid()) return Qt::NoItemFlags;
  Qt::ItemFlags f = Qt::ItemIsEnabled | Qt::ItemIsSelectable;
  if (doc_ && !doc_->isLocked()) f |= Qt::ItemIsUserCheckable;
  return f;
}

Filmstrip::Filmstrip(SequenceDocument* doc, QWidget* parent)
    : QListView(parent), doc_(doc), model_(new FrameListModel(doc, this)) {
  setObjectName(QStringLiteral("filmstrip"));
  setModel(model_);
  setViewMode(QListView::IconMode);
  setFlow(QListView::LeftToRight);
  setWrapping(false);
  setMovement(QListView::Static);
  setResizeMode(QListView::Adjust);
  setUniformItemSizes(true);
  setIconSize(QSize(kThumbWidth, kThumbHeight));
  setSpacing(4);
  setHorizontalScrollBarPolicy(Qt::ScrollBarAsNeeded);
  setVerticalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  setSelectionMode(QAbstractItemView::SingleSelection);
  const int h = kThumbHeight + fontMetrics().height() * 2 + 28;
  setMinimumHeight(h);
  setMaximumHeight(h + 8);
  connect(selectionModel(), &QItemSelectionModel::currentChanged, this,
          [this](const QModelIndex& current) {
            if (current.isValid()) doc_->showFrame(current.row());
          });
}

}  // namespace fl::ui
