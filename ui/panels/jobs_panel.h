#pragma once
// Views of the JobRunner: a compact progress widget for the status bar (stage, bar, Cancel)
// and the Jobs dock (the running job with its stage and Cancel, and a history of outcomes).
#include <QElapsedTimer>
#include <QWidget>

#include "ui/jobs/job_runner.h"

class QLabel;
class QListWidget;
class QProgressBar;
class QPushButton;
class QToolButton;

namespace fl::ui {

class JobProgressWidget : public QWidget {
  Q_OBJECT

 public:
  explicit JobProgressWidget(JobRunner* runner, QWidget* parent = nullptr);
  QToolButton* cancelButton() const { return cancel_; }

 private:
  QLabel* stage_;
  QProgressBar* bar_;
  QToolButton* cancel_;
  QElapsedTimer clock_;
};

class JobsPanel : public QWidget {
  Q_OBJECT

 public:
  explicit JobsPanel(JobRunner* runner, QWidget* parent = nullptr);
  QPushButton* cancelButton() const { return cancel_; }
  QListWidget* history() const { return history_; }

 private:
  QLabel* title_;
  QLabel* stage_;
  QProgressBar* bar_;
  QPushButton* cancel_;
  QListWidget* history_;
  QElapsedTimer clock_;
};

// "12.3 s", "850 ms".
QString formatDuration(double seconds);

// The time left of a job `fraction` done after `elapsedSeconds`, assuming the rest goes at the
// same pace: "about 40 s left", "about 3 min left"; empty while too little is known (under 5 %
// or 2 s: the first stage's pace says little), when done, or for an unknown fraction (< 0).
QString etaText(double elapsedSeconds, double fraction);

}  // namespace fl::ui
