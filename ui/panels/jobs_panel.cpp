#include "ui/panels/jobs_panel.h"

#include <algorithm>

#include <QCoreApplication>
#include <QHBoxLayout>
#include <QLabel>
#include <QListWidget>
#include <QProgressBar>
#include <QPushButton>
#include <QStyle>
#include <QToolButton>
#include <QVBoxLayout>

namespace fl::ui {
namespace {

void showProgress(QProgressBar* bar, double fraction) {
  if (fraction < 0.0) return;  // "cancelling…": keep the bar where it was
  bar->setRange(0, 1000);
  bar->setValue(qRound(fraction * 1000));
}

// "title: stage — about 40 s left".
QString withEta(QString text, const QElapsedTimer& clock, double fraction) {
  const QString eta = etaText(clock.isValid() ? clock.elapsed() / 1000.0 : 0.0, fraction);
  if (!eta.isEmpty()) text += QStringLiteral(" — ") + eta;
  return text;
}

}  // namespace

QString etaText(double elapsedSeconds, double fraction) {
  if (fraction < 0.05 || fraction >= 1.0 || elapsedSeconds < 2.0) return {};
  const double left = elapsedSeconds * (1.0 - fraction) / fraction;
  if (left < 60.0) return QCoreApplication::translate("fl::ui::JobsPanel", "about %1 s left").arg(std::max(1, qRound(left)));
  if (left < 3600.0) return QCoreApplication::translate("fl::ui::JobsPanel", "about %1 min left").arg(qRound(left / 60.0));
  return QCoreApplication::translate("fl::ui::JobsPanel", "about %1 h left").arg(left / 3600.0, 0, 'f', 1);
}

QString formatDuration(double seconds) {
  return seconds < 1.0 ? QStringLiteral("%1 ms").arg(qRound(seconds * 1000))
                       : QStringLiteral("%1 s").arg(seconds, 0, 'f', 1);
}

JobProgressWidget::JobProgressWidget(JobRunner* runner, QWidget* parent) : QWidget(parent) {
  stage_ = new QLabel(this);
  bar_ = new QProgressBar(this);
  bar_->setMaximumWidth(160);
  bar_->setMaximumHeight(16);
  bar_->setTextVisible(false);
  cancel_ = new QToolButton(this);
  cancel_->setObjectName(QStringLiteral("jobCancelButton"));
  cancel_->setText(tr("Cancel"));
  cancel_->setToolTip(tr("Cancel the running job (Esc)"));
  cancel_->setToolButtonStyle(Qt::ToolButtonTextOnly);
  auto* layout = new QHBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  layout->addWidget(stage_);
  layout->addWidget(bar_);
  layout->addWidget(cancel_);
  setVisible(false);

  connect(cancel_, &QToolButton::clicked, runner, &JobRunner::cancel);
  connect(runner, &JobRunner::started, this, [this](const QString& title) {
    clock_.start();
    stage_->setText(title);
    bar_->setRange(0, 0);
    cancel_->setEnabled(true);
    setVisible(true);
  });
  connect(runner, &JobRunner::progressChanged, this, [this, runner](double f, const QString& s) {
    stage_->setText(withEta(QStringLiteral("%1: %2").arg(runner->title(), s), clock_, f));
    showProgress(bar_, f);
  });
  connect(runner, &JobRunner::cancelRequested, this, [this]() { cancel_->setEnabled(false); });
  connect(runner, &JobRunner::busyChanged, this, [this](bool busy) {
    if (!busy) setVisible(false);
  });
}

JobsPanel::JobsPanel(JobRunner* runner, QWidget* parent) : QWidget(parent) {
  title_ = new QLabel(tr("No job running."), this);
  QFont bold = title_->font();
  bold.setBold(true);
  title_->setFont(bold);
  stage_ = new QLabel(this);
  stage_->setWordWrap(true);
  bar_ = new QProgressBar(this);
  bar_->setRange(0, 1000);
  bar_->setValue(0);
  bar_->setEnabled(false);
  bar_->setTextVisible(false);
  cancel_ = new QPushButton(tr("Cancel"), this);
  cancel_->setObjectName(QStringLiteral("jobsPanelCancel"));
  cancel_->setEnabled(false);
  history_ = new QListWidget(this);
  history_->setObjectName(QStringLiteral("jobHistory"));

  auto* row = new QHBoxLayout();
  row->addWidget(bar_, 1);
  row->addWidget(cancel_);
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(4, 4, 4, 4);
  layout->addWidget(title_);
  layout->addWidget(stage_);
  layout->addLayout(row);
  layout->addWidget(new QLabel(tr("History"), this));
  layout->addWidget(history_, 1);

  connect(cancel_, &QPushButton::clicked, runner, &JobRunner::cancel);
  connect(runner, &JobRunner::started, this, [this](const QString& title) {
    clock_.start();
    title_->setText(title);
    stage_->clear();
    bar_->setEnabled(true);
    bar_->setTextVisible(true);
    bar_->setValue(0);
    cancel_->setEnabled(true);
  });
  connect(runner, &JobRunner::progressChanged, this, [this](double f, const QString& s) {
    stage_->setText(withEta(s, clock_, f));
    showProgress(bar_, f);
  });
  connect(runner, &JobRunner::cancelRequested, this, [this]() { cancel_->setEnabled(false); });
  connect(runner, &JobRunner::finished, this,
          [this, runner](JobRunner::Outcome outcome, const QString& message, double seconds) {
            QString text;
            QIcon icon;
            switch (outcome) {
              case JobRunner::Outcome::Succeeded:
                text = tr("%1 — done in %2").arg(runner->title(), formatDuration(seconds));
                icon = style()->standardIcon(QStyle::SP_DialogApplyButton);
                break;
              case JobRunner::Outcome::Cancelled:
                text = tr("%1 — cancelled").arg(runner->title());
                icon = style()->standardIcon(QStyle::SP_DialogCancelButton);
                break;
              case JobRunner::Outcome::Failed:
                text = tr("%1 — failed: %2").arg(runner->title(), message);
                icon = style()->standardIcon(QStyle::SP_MessageBoxCritical);
                break;
            }
            auto* item = new QListWidgetItem(icon, text);
            item->setToolTip(text);
            history_->insertItem(0, item);
            title_->setText(tr("No job running."));
            stage_->setText(text);
            bar_->setValue(outcome == JobRunner::Outcome::Succeeded ? 1000 : 0);
            bar_->setTextVisible(false);
            bar_->setEnabled(false);
            cancel_->setEnabled(false);
          });
}

}  // namespace fl::ui
