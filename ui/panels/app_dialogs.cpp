#include "ui/panels/app_dialogs.h"

#include <algorithm>

#include <QAction>
#include <QApplication>
#include <QDialogButtonBox>
#include <QDir>
#include <QFileInfo>
#include <QFormLayout>
#include <QHeaderView>
#include <QLabel>
#include <QMenu>
#include <QMenuBar>
#include <QSettings>
#include <QSpinBox>
#include <QTableWidget>
#include <QVBoxLayout>

namespace fl::ui {

namespace {

const char* const kAutosaveKey = "preferences/autosaveMinutes";

// "File ▸ Export" for an action in a (sub)menu of the menu bar; empty when it is in none.
QString menuPath(QMenu* menu, QAction* target, const QString& prefix) {
  for (QAction* a : menu->actions()) {
    if (a == target) return prefix;
    if (a->menu()) {
      const QString p = menuPath(a->menu(), target, prefix + QStringLiteral(" ▸ ") + a->menu()->title().remove(QLatin1Char('&')));
      if (!p.isEmpty()) return p;
    }
  }
  return {};
}

}  // namespace

Preferences Preferences::load() {
  Preferences p;
  p.autosaveMinutes = std::clamp(QSettings().value(QLatin1String(kAutosaveKey), p.autosaveMinutes).toInt(), 1, 120);
  return p;
}

void Preferences::save() const { QSettings().setValue(QLatin1String(kAutosaveKey), autosaveMinutes); }

PreferencesDialog::PreferencesDialog(const Preferences& current, QWidget* parent) : QDialog(parent) {
  setObjectName(QStringLiteral("preferencesDialog"));
  setWindowTitle(tr("Preferences"));
  autosave_ = new QSpinBox(this);
  autosave_->setObjectName(QStringLiteral("autosaveMinutes"));
  autosave_->setRange(1, 120);
  autosave_->setSuffix(tr(" min"));
  autosave_->setValue(current.autosaveMinutes);
  autosave_->setToolTip(tr("A modified project is written to the autosave folder this often (recovered after a crash)"));
  auto* form = new QFormLayout;
  form->addRow(tr("Autosave every"), autosave_);
  auto* buttons = new QDialogButtonBox(QDialogButtonBox::Ok | QDialogButtonBox::Cancel, this);
  connect(buttons, &QDialogButtonBox::accepted, this, &QDialog::accept);
  connect(buttons, &QDialogButtonBox::rejected, this, &QDialog::reject);
  auto* layout = new QVBoxLayout(this);
  layout->addLayout(form);
  layout->addWidget(buttons);
}

Preferences PreferencesDialog::preferences() const {
  Preferences p;
  p.autosaveMinutes = autosave_->value();
  return p;
}

QDialog* showShortcutsDialog(QWidget* window) {
  auto* d = new QDialog(window);
  d->setObjectName(QStringLiteral("shortcutsDialog"));
  d->setWindowTitle(QApplication::translate("fl::ui::ShortcutsDialog", "Keyboard Shortcuts"));
  d->setAttribute(Qt::WA_DeleteOnClose);
  struct Row {
    QString where, name, keys;
  };
  std::vector<Row> rows;
  QMenuBar* bar = window->findChild<QMenuBar*>();
  for (QAction* a : window->findChildren<QAction*>()) {
    if (a->shortcuts().isEmpty() || a->text().isEmpty()) continue;
    QString where;
    if (bar)
      for (QAction* top : bar->actions())
        if (top->menu() && where.isEmpty()) where = menuPath(top->menu(), a, top->menu()->title().remove(QLatin1Char('&')));
    QStringList keys;
    for (const QKeySequence& k : a->shortcuts()) keys << k.toString(QKeySequence::NativeText);
    // A single-key tool shortcut acts inside its workspace only (Facade tools).
    if (where.isEmpty() && a->shortcutContext() == Qt::WidgetWithChildrenShortcut)
      where = QApplication::translate("fl::ui::ShortcutsDialog", "Tool bar of the workspace");
    const Row r{where, a->text().remove(QLatin1Char('&')), keys.join(QStringLiteral(", "))};
    if (std::none_of(rows.begin(), rows.end(), [&](const Row& o) { return o.name == r.name && o.keys == r.keys; }))
      rows.push_back(r);
  }
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) {
    return a.where != b.where ? a.where < b.where : a.name < b.name;
  });
  auto* table = new QTableWidget(static_cast<int>(rows.size()), 3, d);
  table->setObjectName(QStringLiteral("shortcutsTable"));
  table->setHorizontalHeaderLabels({QApplication::translate("fl::ui::ShortcutsDialog", "Menu"),
                                    QApplication::translate("fl::ui::ShortcutsDialog", "Action"),
                                    QApplication::translate("fl::ui::ShortcutsDialog", "Shortcut")});
  table->verticalHeader()->hide();
  table->setEditTriggers(QAbstractItemView::NoEditTriggers);
  for (int i = 0; i < static_cast<int>(rows.size()); ++i) {
    const Row& r = rows[static_cast<std::size_t>(i)];
    table->setItem(i, 0, new QTableWidgetItem(r.where));
    table->setItem(i, 1, new QTableWidgetItem(r.name));
    table->setItem(i, 2, new QTableWidgetItem(r.keys));
  }
  table->resizeColumnsToContents();
  table->horizontalHeader()->setStretchLastSection(true);
  auto* buttons = new QDialogButtonBox(QDialogButtonBox::Close, d);
  QObject::connect(buttons, &QDialogButtonBox::rejected, d, &QDialog::close);
  auto* layout = new QVBoxLayout(d);
  layout->addWidget(table);
  layout->addWidget(buttons);
  d->resize(620, 560);
  d->show();
  return d;
}

QString documentationFile() {
  const QDir bin(QCoreApplication::applicationDirPath());
  for (const QString& rel : {QStringLiteral("../share/doc/facadelab/README.md"), QStringLiteral("../../README.md"),
                             QStringLiteral("../README.md")}) {
    const QFileInfo fi(bin.filePath(rel));
    if (fi.isFile()) return fi.canonicalFilePath();
  }
  return {};
}

}  // namespace fl::ui
