#pragma once
// Helpers shared by the Facade workspace's UI tests (facade_test.cpp, facade_semantics_test.cpp).
#include <memory>
#include <optional>

#include <QtTest>

#include <QComboBox>
#include <QMenuBar>
#include <QToolBar>

#include "tests/ui/ui_test_util.h"
#include "ui/documents/facade_document.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/facade_panel.h"
#include "ui/tools/tool.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/facade_workspace.h"

namespace fl::ui::test {

// The Facade tests' window: 1280 × 860 (the other workspaces' tests use 1280 × 800), the size
// their clicks and zooms were written against.
inline std::unique_ptr<MainWindow> makeFacadeWindow(MainWindowOptions o = testOptions()) {
  return makeWindow(o, QSize(1280, 860));
}

inline FacadeWorkspace* facadeWs(MainWindow& w) {
  return qobject_cast<FacadeWorkspace*>(w.workspace(QStringLiteral("facade")));
}

// Chooses the lattice tokenizer in the Options panel, as a user would (one undo step when it
// changes). The default is the learned window evidence when the model is installed, which
// resources/models/windows.onnx is for a build tree.
inline void chooseTokenizer(FacadeWorkspace* ws, fl::lattice::TokenizerKind kind) {
  auto* box = ws->panel()->findChild<QComboBox*>(QStringLiteral("latticeTokenizer"));
  QVERIFY(box);
  const QString name = QString::fromStdString(fl::lattice::toString(kind));
  QVERIFY(box->findText(name) >= 0);
  box->setCurrentText(name);
  QVERIFY(ws->facadeDocument()->options().lattice.tokenizer == kind);
}

// Opens `image` in the Facade workspace, runs Find Windows (with `tokenizer` when given) and
// fits the view; false when any of it fails or no lattice was found.
inline bool openAndFind(MainWindow& w, const QString& image,
                        std::optional<fl::lattice::TokenizerKind> tokenizer = std::nullopt) {
  if (!w.openImage(image) || !w.waitForJobs(60000)) return false;
  auto* ws = facadeWs(w);
  if (tokenizer) {
    chooseTokenizer(ws, *tokenizer);
    if (QTest::currentTestFailed()) return false;
  }
  if (w.currentWorkspaceId() != QStringLiteral("facade") || !ws->action(QStringLiteral("findWindows"))->isEnabled())
    return false;
  ws->action(QStringLiteral("findWindows"))->trigger();
  if (!w.waitForJobs(60000) || w.jobRunner()->lastOutcome() != JobRunner::Outcome::Succeeded) return false;
  ws->view()->fitToWindow();
  QApplication::processEvents();
  return !ws->facadeDocument()->lattice().empty();
}

// Most Facade tests start here: the editor with `image` opened and Find Windows run. On failure
// (openAndFind false) `doc` is null.
struct FoundWindows {
  std::unique_ptr<MainWindow> w;
  FacadeWorkspace* ws = nullptr;
  FacadeDocument* doc = nullptr;
};
inline FoundWindows findWindowsIn(const QString& image,
                                  std::optional<fl::lattice::TokenizerKind> tokenizer = std::nullopt) {
  FoundWindows f{makeFacadeWindow(), nullptr, nullptr};
  if (!openAndFind(*f.w, image, tokenizer)) return f;
  f.ws = facadeWs(*f.w);
  f.doc = f.ws->facadeDocument();
  return f;
}

// Clicks the workspace tool bar's button of a tool.
inline void chooseTool(FacadeWorkspace* ws, const QString& id) {
  QWidget* b = ws->toolBar()->widgetForAction(ws->action(QStringLiteral("tool.") + id));
  QVERIFY2(b, qPrintable(id));
  QTest::mouseClick(b, Qt::LeftButton);
  QCOMPARE(ws->toolController()->tool() ? ws->toolController()->tool()->id() : QStringLiteral("pan"), id);
}

// Triggers a Facade menu item as a user would (menu bar -> menu -> action).
inline void triggerMenu(MainWindow& w, const QString& name) {
  auto* menu = w.menuBar()->findChild<QMenu*>(QStringLiteral("facadeMenu"));
  QVERIFY(menu);
  QAction* a = facadeWs(w)->action(name);
  QVERIFY(a && menu->actions().contains(a));
  QVERIFY2(a->isEnabled(), qPrintable(name + QStringLiteral(" is disabled")));
  a->trigger();
}

// A lattice node's centre in image pixels, as the view draws it.
inline QPointF centre(const fl::lattice::EditableLattice& l, int node) {
  const auto& c = l.nodes[static_cast<std::size_t>(node)].center;
  return {c.x, c.y};
}

}  // namespace fl::ui::test
