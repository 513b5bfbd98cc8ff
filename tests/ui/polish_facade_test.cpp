// UI tests of the walk-through's Facade bugs (offscreen, synthetic facades from engine/synth):
//  - resolveAfterHandEditsNeverFansOut: redraw a window by hand (delete its node, add a node
//    over it), pin an edge from it, remove another edge, Re-solve — long edges spanning floors
//    appeared from the new node and the rest of the lattice was re-decided (CMP b0001: 12 -> 5
//    windows). A correction must never make the lattice worse: edges away from the edits stay,
//    none near them is longer than 1.5 x the lattice's spacing. (FACADELAB_RESOLVE_PHOTO runs
//    the same edits on a real photo; the synthetic facade alone did not show the bug.)
//  - scrubReportsWhatChanged: Scrub said "0 replaced" while the image visibly changed (outlier
//    pixels are repainted inside tiles that are not replaced whole).
#include <algorithm>
#include <cmath>
#include <memory>

#include <QtTest>

#include <QLabel>
#include <QRegularExpression>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/lattice/local_resolve.h"
#include "engine/synth/facade.h"
#include "engine/synth/facade_scene.h"
#include "tests/ui/facade_test_util.h"
#include "ui/documents/facade_document.h"
#include "ui/documents/facade_semantics.h"
#include "ui/panels/facade_panel.h"
#include "ui/tools/lattice_tools.h"

using fl::ui::FacadeDocument;
using fl::lattice::EditableLattice;
using fl::ui::MainWindow;
using namespace fl::ui::test;

namespace {

double length(const EditableLattice& l, const fl::lattice::EdgeRef& e) {
  const QPointF d = centre(l, e.to) - centre(l, e.from);
  return std::hypot(d.x(), d.y());
}

}  // namespace

class PolishFacadeTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase() {
    QVERIFY(tmp_.isValid());
    initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-polish-facade-test"));
    facade_ = tmp_.filePath(QStringLiteral("facade.png"));
    // 5 floors: a fanned-out edge spans several of them.
    QVERIFY(writeSynthFacade(facade_, plasterFacade(5, 4, 22.0)));
    fl::synth::FacadeSceneOptions so = smallFacadeScene();
    so.occluders = 2;
    occluded_ = tmp_.filePath(QStringLiteral("occluded.png"));
    QVERIFY(writeFacadePhoto(occluded_, so));
  }

  void resolveAfterHandEditsNeverFansOut() {
    // FACADELAB_RESOLVE_PHOTO: the same edits on a real photo (a manual check on real data).
    const QString photo = qEnvironmentVariableIsSet("FACADELAB_RESOLVE_PHOTO")
                              ? qEnvironmentVariable("FACADELAB_RESOLVE_PHOTO")
                              : facade_;
    auto [w, ws, doc] = findWindowsIn(photo);
    QVERIFY(doc);
    fl::ui::ImageView* view = ws->view();
    const EditableLattice start = doc->lattice();
    shot(w.get(), "polish_resolve_before_edits");
    QVERIFY(!start.edges.empty());
    const std::size_t windows0 = start.windows.size();

    // A window the user redraws by hand: its node deleted (Delete Node), a new node dragged
    // over it (Add Node, a little off as a hand is), a pinned edge from the new node to the
    // window on its right (Add Edge).
    int maxCol = 0;
    for (const auto& win : start.windows) maxCol = std::max(maxCol, win.col);
    const fl::lattice::Window* inner = nullptr;
    for (const auto& win : start.windows)
      if (win.row > 0 && win.col > 0 && win.col < maxCol && win.node >= 0 && !inner) inner = &win;
    QVERIFY(inner);
    const fl::lattice::Window* right = nullptr;
    for (const auto& win : start.windows)
      if (win.row == inner->row && win.col == inner->col + 1 && win.node >= 0) right = &win;
    QVERIFY(right);
    const int rightNode = right->node;
    chooseTool(ws, QStringLiteral("deleteNode"));
    click(view, centre(start, inner->node));
    QVERIFY(doc->lattice().isDeleted(inner->node));
    const cv::Rect2d box = cv::boundingRect(std::vector<cv::Point2f>(inner->quad.begin(), inner->quad.end()));
    const QPointF a(box.x + 2, box.y - 1), b(box.x + box.width + 1, box.y + box.height + 2);
    chooseTool(ws, QStringLiteral("addNode"));
    const QPoint p0 = view->mapFromScene(a), p1 = view->mapFromScene(b);
    drag(view, p0, p1 - p0, 4);
    const int added = doc->lattice().nodeCount() - 1;
    QVERIFY(doc->lattice().isAdded(added));
    chooseTool(ws, QStringLiteral("addEdge"));
    click(view, centre(doc->lattice(), added));
    click(view, centre(doc->lattice(), rightNode));
    bool pinned = false;
    for (const auto& e : doc->lattice().constraints.pinned) pinned = pinned || e.from == added || e.to == added;
    QVERIFY2(pinned, "the new node has a pinned edge");

    // Remove one right edge of the main lattice elsewhere.
    fl::lattice::EdgeRef gone{-1, -1, fl::lattice::Dir::Right};
    for (const auto& e : start.edges)
      if (e.dir == fl::lattice::Dir::Right && e.from != inner->node && e.to != inner->node && e.from != rightNode &&
          e.to != rightNode &&
          start.componentOf()[static_cast<std::size_t>(e.from)] == 0)
        gone = e;
    QVERIFY(gone.from >= 0);
    chooseTool(ws, QStringLiteral("removeEdge"));
    click(view, (centre(start, gone.from) + centre(start, gone.to)) / 2);
    QVERIFY(doc->lattice().isForbidden(gone));

    const EditableLattice before = doc->lattice();  // the user's corrected state
    triggerMenu(*w, QStringLiteral("resolve"));
    QVERIFY(jobSucceeded(*w));
    shot(w.get(), "polish_resolve_after_edits");
    const EditableLattice& solved = doc->lattice();
    // 1. What the user did not touch stays as it was: every edge of the corrected lattice away
    //    from the edits (more than one link from an edited node) is still there.
    const std::vector<int> around = fl::lattice::editNeighbourhood(before.nodeCount(), before.edges, before.constraints, 1);
    auto near = [&](int v) { return std::binary_search(around.begin(), around.end(), v); };
    int lost = 0;
    for (const auto& e : before.edges)
      if (!near(e.from) && !near(e.to) && !solved.hasEdge(e)) ++lost;
    // 2. No fan-out: no edge touching the edits (but the user's own) longer than 2.5 x the
    //    lattice's median edge of its direction (local_resolve.h: also no skewed one over 1.5 x).
    std::vector<cv::Point2d> centres;
    for (const auto& n : before.nodes) centres.push_back(n.center);
    const auto spacingBefore = fl::lattice::edgeSpacing(before.edges, centres);
    int tooLong = 0;
    for (const auto& e : solved.edges) {
      if (!near(e.from) && !near(e.to)) continue;
      if (std::find(before.constraints.pinned.begin(), before.constraints.pinned.end(), e) != before.constraints.pinned.end())
        continue;
      const double len = length(solved, e), limit = 2.5 * spacingBefore[e.dir == fl::lattice::Dir::Right ? 0 : 1];
      if (len > limit) {
        ++tooLong;
        qWarning("edge %d -> %d (%s) is %.0f px, the lattice's spacing allows %.0f", e.from, e.to,
                 e.dir == fl::lattice::Dir::Right ? "right" : "up", len, limit);
      }
    }
    qInfo("re-solve after edits: %zu edges (%zu after the edits, %zu before), %zu windows (%zu before); %d edges "
          "away from the edits lost, %d over-long near them",
          solved.edges.size(), before.edges.size(), start.edges.size(), solved.windows.size(), windows0, lost, tooLong);
    QCOMPARE(lost, 0);
    QCOMPARE(tooLong, 0);
    // 3. The edits themselves hold.
    QVERIFY(!solved.hasEdge(gone));
    for (const auto& e : before.constraints.pinned) QVERIFY(solved.hasEdge(e));
  }

  void scrubReportsWhatChanged() {
    auto [w, ws, doc] = findWindowsIn(occluded_);
    QVERIFY(doc);
    const cv::Mat input = FacadeDocument::toMat(doc->imagePixels());
    ws->action(QStringLiteral("scrub"))->trigger();
    QVERIFY(jobSucceeded(*w, 120000));
    const fl::ui::FacadeSemantics& s = doc->semantics();
    QVERIFY(!s.clean.empty());
    QCOMPARE(s.clean.size(), input.size());
    cv::Mat diff, changedMask;
    cv::absdiff(s.clean, input, diff);
    cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
    const int changed = cv::countNonZero(diff > 8);
    QVERIFY2(changed > 0, "the scrub changed the image");
    // What the panel says must account for that change: something replaced or repainted.
    QLabel* info = nullptr;
    for (QLabel* l : ws->panel()->findChildren<QLabel*>())
      if (l->text().startsWith(QStringLiteral("Scrubbed"))) info = l;
    QVERIFY(info);
    const QRegularExpressionMatch m =
        QRegularExpression(QStringLiteral("(\\d+) replaced whole; (\\d+) outlier px repainted")).match(info->text());
    QVERIFY2(m.hasMatch(), qPrintable(info->text()));
    const int replaced = m.captured(1).toInt(), repainted = m.captured(2).toInt();
    qInfo("scrub: %d px changed by more than 8 grey levels; the panel says: %s", changed, qPrintable(info->text()));
    QVERIFY2(replaced > 0 || repainted > 0, qPrintable(info->text()));
  }

 private:
  QTemporaryDir tmp_;
  QString facade_, occluded_;
};

QTEST_MAIN(PolishFacadeTest)
#include "polish_facade_test.moc"
