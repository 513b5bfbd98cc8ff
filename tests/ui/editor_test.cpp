// UI tests: real widgets, driven with QTest under QT_QPA_PLATFORM=offscreen.
#include <QtTest>

#include "ui/main_window.h"
#include "ui/workspaces/workspace.h"

class EditorTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase() { QStandardPaths::setTestModeEnabled(true); }
  void hasThreeWorkspaces() {
    fl::ui::MainWindow w({false});
    QVERIFY(w.workspace(QStringLiteral("aerial")));
    QVERIFY(w.workspace(QStringLiteral("sequence")));
    QVERIFY(w.workspace(QStringLiteral("facade")));
  }
};

QTEST_MAIN(EditorTest)
#include "editor_test.moc"
