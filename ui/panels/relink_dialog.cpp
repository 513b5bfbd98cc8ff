#include "ui/panels/relink_dialog.h"

#include <filesystem>

#include <QDialogButtonBox>
#include <QDir>
#include <QFileDialog>
#include <QFileInfo>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QLineEdit>
#include <QPushButton>
#include <QTableWidget>
#include <QVBoxLayout>

#include "engine/core/error.h"

namespace fl::ui {
namespace {

namespace fs = std::filesystem;

QString q(const fs::path& p) { return QString::fromStdString(p.string()); }

bool isFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

bool isDir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

}  // namespace

QList<MissingInput> findMissingInputs(const fl::io::Project& p) {
  QList<MissingInput> out;
  if (!p.sequence_folder.empty() || !p.sequence_files.empty()) {
    const fs::path folder = !p.sequence_folder.empty() ? p.sequence_folder
                                                       : p.sequence_files.front().parent_path();
    int missing = 0;
    for (const auto& f : p.sequence_files) missing += isFile(f) ? 0 : 1;
    if (!isDir(folder)) {
      out.push_back({QStringLiteral("sequence"), QObject::tr("Sequence folder"), q(folder), true,
                     QObject::tr("folder not found")});
    } else if (missing > 0) {
      out.push_back({QStringLiteral("sequence"), QObject::tr("Sequence folder"), q(folder), true,
                     QObject::tr("%1 of %2 frames not found").arg(missing).arg(p.sequence_files.size())});
    }
  }
  auto file = [&](const char* key, const QString& label, const fs::path& path) {
    if (!path.empty() && !isFile(path))
      out.push_back({QString::fromLatin1(key), label, q(path), false, QObject::tr("file not found")});
  };
  file("facade", QObject::tr("Facade image"), p.facade_image);
  file("aerial", QObject::tr("Aerial image"), p.aerial_image);
  file("footprints", QObject::tr("Footprints (GeoJSON)"), p.footprints);
  file("gps", QObject::tr("GPS track (GPX)"), p.gps_track);
  // 3D model texture files: key "model.texture.<entry>.clean" / ".median".
  for (std::size_t i = 0; i < p.model_textures.size(); ++i) {
    const fl::io::ProjectModelTexture& t = p.model_textures[i];
    if (t.source != "file") continue;
    const QString building = QString::fromStdString(t.building.empty() ? std::to_string(t.building_index) : t.building);
    const QString key = QStringLiteral("model.texture.%1.").arg(i);
    file((key + QStringLiteral("clean")).toLatin1().constData(),
         QObject::tr("Texture of facade %1, building %2").arg(t.facade).arg(building), t.clean);
    file((key + QStringLiteral("median")).toLatin1().constData(),
         QObject::tr("Median texture of facade %1, building %2").arg(t.facade).arg(building), t.median);
  }
  return out;
}

QString describeMissing(const QList<MissingInput>& missing) {
  QStringList lines;
  for (const MissingInput& m : missing)
    lines << QStringLiteral("%1: %2 (%3)").arg(m.label, QDir::toNativeSeparators(m.path), m.detail);
  return lines.join(QLatin1Char('\n'));
}

fl::io::Project relinkInputs(fl::io::Project p, const QMap<QString, QString>& newPaths) {
  for (auto it = newPaths.begin(); it != newPaths.end(); ++it) {
    if (it.value().isEmpty()) continue;
    const fs::path np = fs::absolute(fs::path(QFileInfo(it.value()).absoluteFilePath().toStdString()));
    const std::string where = it.value().toStdString();
    if (it.key() == QStringLiteral("sequence")) {
      if (!isDir(np)) throw InputError(where, "sequence folder: no such folder");
      std::vector<fs::path> files;
      for (const auto& f : p.sequence_files) {
        const fs::path moved = np / f.filename();
        if (!isFile(moved))
          throw InputError(where, "sequence folder: frame " + f.filename().string() +
                                      " of the project is not in this folder");
        files.push_back(moved);
      }
      p.sequence_folder = np;
      p.sequence_files = files;
      continue;
    }
    fs::path* target = nullptr;
    if (it.key().startsWith(QStringLiteral("model.texture."))) {
      const QStringList parts = it.key().split(QLatin1Char('.'));
      bool ok = parts.size() == 4;
      const std::size_t i = ok ? parts[2].toULong(&ok) : 0;
      if (ok && i < p.model_textures.size() && parts[3] == QStringLiteral("clean")) target = &p.model_textures[i].clean;
      if (ok && i < p.model_textures.size() && parts[3] == QStringLiteral("median")) target = &p.model_textures[i].median;
    }
    if (it.key() == QStringLiteral("facade")) target = &p.facade_image;
    else if (it.key() == QStringLiteral("aerial")) target = &p.aerial_image;
    else if (it.key() == QStringLiteral("footprints")) target = &p.footprints;
    else if (it.key() == QStringLiteral("gps")) target = &p.gps_track;
    if (!target) throw InputError(where, "unknown input \"" + it.key().toStdString() + "\"");
    if (!isFile(np)) throw InputError(where, "no such file");
    *target = np;
  }
  return p;
}

RelinkDialog::RelinkDialog(const fl::io::Project& project, const QList<MissingInput>& missing,
                           QWidget* parent)
    : QDialog(parent), project_(project), result_(project), missing_(missing) {
  setObjectName(QStringLiteral("relinkDialog"));
  setWindowTitle(tr("Relink Inputs"));
  auto* layout = new QVBoxLayout(this);
  auto* intro = new QLabel(
      tr("These inputs of the project are not where it says. Choose where they are now; the "
         "project file changes only when you save it."),
      this);
  intro->setWordWrap(true);
  layout->addWidget(intro);
  table_ = new QTableWidget(static_cast<int>(missing_.size()), 4, this);
  table_->setHorizontalHeaderLabels({tr("Input"), tr("Was"), tr("Problem"), tr("New location")});
  table_->horizontalHeader()->setSectionResizeMode(3, QHeaderView::Stretch);
  table_->verticalHeader()->hide();
  for (int r = 0; r < static_cast<int>(missing_.size()); ++r) {
    const MissingInput& m = missing_[r];
    auto item = [](const QString& t) {
      auto* i = new QTableWidgetItem(t);
      i->setFlags(i->flags() & ~Qt::ItemIsEditable);
      return i;
    };
    table_->setItem(r, 0, item(m.label));
    table_->setItem(r, 1, item(QDir::toNativeSeparators(m.path)));
    table_->setItem(r, 2, item(m.detail));
    auto* cell = new QWidget(table_);
    auto* h = new QHBoxLayout(cell);
    h->setContentsMargins(0, 0, 0, 0);
    auto* edit = new QLineEdit(cell);
    edit->setObjectName(QStringLiteral("relink.") + m.key);
    edit->setPlaceholderText(m.folder ? tr("new folder") : tr("new file"));
    auto* button = new QPushButton(tr("Browse…"), cell);
    connect(button, &QPushButton::clicked, this, [this, r]() { browse(r); });
    h->addWidget(edit);
    h->addWidget(button);
    table_->setCellWidget(r, 3, cell);
    edits_.push_back(edit);
  }
  table_->resizeColumnsToContents();
  layout->addWidget(table_);
  error_ = new QLabel(this);
  error_->setObjectName(QStringLiteral("relinkError"));
  error_->setStyleSheet(QStringLiteral("color: #c0392b"));
  error_->setWordWrap(true);
  error_->hide();
  layout->addWidget(error_);
  auto* buttons = new QDialogButtonBox(QDialogButtonBox::Ok | QDialogButtonBox::Cancel, this);
  buttons->button(QDialogButtonBox::Ok)->setText(tr("Relink"));
  connect(buttons, &QDialogButtonBox::accepted, this, &RelinkDialog::accept);
  connect(buttons, &QDialogButtonBox::rejected, this, &RelinkDialog::reject);
  layout->addWidget(buttons);
  resize(820, 160 + 34 * static_cast<int>(missing_.size()));
}

void RelinkDialog::browse(int row) {
  const MissingInput& m = missing_[row];
  const QString start = QFileInfo(m.path).absolutePath();
  const QString chosen = m.folder
                             ? QFileDialog::getExistingDirectory(this, tr("Where is %1?").arg(m.label), start)
                             : QFileDialog::getOpenFileName(this, tr("Where is %1?").arg(m.label), start);
  if (!chosen.isEmpty()) edits_[row]->setText(chosen);
}

bool RelinkDialog::setNewPath(const QString& key, const QString& path) {
  for (int r = 0; r < static_cast<int>(missing_.size()); ++r) {
    if (missing_[r].key == key) {
      edits_[r]->setText(path);
      return true;
    }
  }
  return false;
}

QMap<QString, QString> RelinkDialog::newPaths() const {
  QMap<QString, QString> out;
  for (int r = 0; r < static_cast<int>(missing_.size()); ++r) {
    const QString t = edits_[r]->text().trimmed();
    if (!t.isEmpty()) out.insert(missing_[r].key, t);
  }
  return out;
}

QString RelinkDialog::errorText() const { return error_->text(); }

void RelinkDialog::accept() {
  const QMap<QString, QString> paths = newPaths();
  if (paths.isEmpty()) {
    error_->setText(tr("Choose a new location for at least one input, or Cancel."));
    error_->show();
    return;
  }
  try {
    result_ = relinkInputs(project_, paths);
  } catch (const std::exception& e) {
    error_->setText(QString::fromStdString(e.what()));
    error_->show();
    return;
  }
  error_->clear();
  error_->hide();
  QDialog::accept();
}

}  // namespace fl::ui
