#pragma once
// The log: job messages, errors, file operations — time-stamped, read-only.
#include <QPlainTextEdit>

namespace fl::ui {

class LogPanel : public QPlainTextEdit {
  Q_OBJECT

 public:
  enum Level { Debug = 0, Info = 1, Warning = 2, Error = 3 };  // = fl::LogLevel
  explicit LogPanel(QWidget* parent = nullptr);
  // Messages below this level are dropped (engine debug chatter by default).
  void setMinimumLevel(int level) { minimum_ = level; }

 private:
  int minimum_ = Info;

 public:

 public Q_SLOTS:
  void append(int level, const QString& message);
};

}  // namespace fl::ui
