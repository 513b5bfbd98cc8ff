#include "ui/panels/log_panel.h"

#include <algorithm>

#include <QTime>

namespace fl::ui {

LogPanel::LogPanel(QWidget* parent) : QPlainTextEdit(parent) {
  setObjectName(QStringLiteral("log"));
  setReadOnly(true);
  setMaximumBlockCount(5000);
  setFont(QFont(QStringLiteral("monospace")));
}

void LogPanel::append(int level, const QString& message) {
  if (level < minimum_) return;
  static const char* const kNames[] = {"debug", "info", "warning", "error"};
  const char* name = kNames[std::clamp(level, 0, 3)];
  appendPlainText(QStringLiteral("%1 %2: %3")
                      .arg(QTime::currentTime().toString(QStringLiteral("HH:mm:ss")),
                           QString::fromLatin1(name), message));
}

}  // namespace fl::ui
