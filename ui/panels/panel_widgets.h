#pragma once
// The few kinds of widget every options panel and workspace side panel builds, made one way:
// named (objectName: what the UI tests and the screenshot scripts find them by) and explained
// (the tool tip), info lines that wrap, the red error line under a form, and the wide text-only
// buttons that trigger a workspace action.
#include <QAction>
#include <QDoubleSpinBox>
#include <QLabel>
#include <QSizePolicy>
#include <QSpinBox>
#include <QString>
#include <QToolButton>
#include <QWidget>

namespace fl::ui {

template <class W>
W* named(W* w, const char* name, const QString& tip = QString()) {
  w->setObjectName(QString::fromLatin1(name));
  if (!tip.isEmpty()) w->setToolTip(tip);
  return w;
}

// A QSpinBox or QDoubleSpinBox of [lo, hi] in steps of `step`.
template <class Spin, class V>
Spin* spinBox(QWidget* parent, V lo, V hi, V step, const char* name, const QString& tip = QString()) {
  auto* s = new Spin(parent);
  s->setRange(lo, hi);
  s->setSingleStep(step);
  return named(s, name, tip);
}

inline QSpinBox* intSpinBox(QWidget* parent, int lo, int hi, int step, const char* name,
                            const QString& tip = QString()) {
  return spinBox<QSpinBox>(parent, lo, hi, step, name, tip);
}

inline QDoubleSpinBox* realSpinBox(QWidget* parent, double lo, double hi, double step, const char* name,
                                   const QString& tip = QString()) {
  return spinBox<QDoubleSpinBox>(parent, lo, hi, step, name, tip);
}

// A word-wrapped info line.
inline QLabel* infoLabel(QWidget* parent, const char* name) {
  auto* l = new QLabel(parent);
  l->setWordWrap(true);
  return named(l, name);
}

// The red line under a form that says why the options were refused; hidden until then.
inline QLabel* errorLabel(QWidget* parent, const char* name) {
  QLabel* l = infoLabel(parent, name);
  l->setStyleSheet(QStringLiteral("color: #e05050"));
  l->hide();
  return l;
}

// A full-width text-only button for a workspace action (its text, enabled state and tool tip
// follow the action).
inline QToolButton* actionButton(QWidget* parent, QAction* action, const char* name) {
  auto* b = new QToolButton(parent);
  b->setDefaultAction(action);
  b->setToolButtonStyle(Qt::ToolButtonTextOnly);
  b->setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Fixed);
  return named(b, name);
}

}  // namespace fl::ui
