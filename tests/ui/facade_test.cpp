// Facade workspace UI tests: real widgets (tool bar buttons, menu actions, mouse events on the
// image view) under QT_QPA_PLATFORM=offscreen, on a synthetic facade from engine/synth. They
// assert document outcomes (quad corners moved by the drag distance, constraints honoured by the
// re-solve, undo restoring exactly), never timings.
#include <memory>

#include <QtTest>

#include <QComboBox>
#include <QListWidget>
#include <QMenuBar>
#include <QSpinBox>
#include <QToolBar>
#include <QToolButton>
#include <QTreeWidget>

#include <opencv2/imgcodecs.hpp>

#include "engine/lattice/lattice.h"
#include "engine/lattice/local_resolve.h"
#include "engine/synth/facade.h"
#include "tests/ui/facade_test_util.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/autosave.h"
#include "ui/documents/facade_document.h"
#include "ui/documents/project_session.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/facade_panel.h"
#include "ui/tools/lattice_tools.h"
#include "ui/tools/split_tool.h"
#include "ui/tools/tool.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/facade_workspace.h"

using fl::ui::FacadeDocument;
using fl::lattice::EditableLattice;
using fl::ui::FacadeWorkspace;
using fl::ui::MainWindow;
using namespace fl::ui::test;

class FacadeTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase();
  void findWindowsOverlayAndUndo();
  void dragCornerMovesQuadOneUndoStep();
  void removeAndPinEdgesThenResolve();
  void addAndDeleteNode();
  void parseDragSplitLockAndReparse();
  void splitEditorAddsAndRemovesSplits();
  void saveReloadAutosaveAndExport();
  void blankWallAndNoImageReportClearly();
  void cancelFindWindowsLeavesDocument();
  void edgeCoverageOptionRanksAndPersists();
  void findWindowsUsesLearnedEvidence();

 private:
  // The split editor's set-up: the synthetic facade opened, Find Windows and Facade ▸ Parse
  // Windows run, the view zoomed on the first `zoomWindows` windows (as a user would to edit
  // splits) and the split tool chosen. Returns the parse as found; a failure is recorded
  // (QTest::currentTestFailed()).
  fl::grammar::EditableParse parseAndZoomForSplits(MainWindow& w, int zoomWindows);
  QTemporaryDir tmp_;
  QString image_;
};

void FacadeTest::initTestCase() {
  QVERIFY(tmp_.isValid());
  fl::ui::test::initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-test"));
  image_ = tmp_.filePath(QStringLiteral("facade.png"));
  QVERIFY(fl::ui::test::writeSynthFacade(image_, fl::ui::test::plasterFacade(3, 4, 26.0)));
}

fl::grammar::EditableParse FacadeTest::parseAndZoomForSplits(MainWindow& w, int zoomWindows) {
  fl::grammar::EditableParse g0;
  [&] {
    QVERIFY(openAndFind(w, image_));
    auto* ws = facadeWs(w);
    triggerMenu(w, QStringLiteral("parse"));
    if (QTest::currentTestFailed()) return;
    QVERIFY(jobSucceeded(w));
    g0 = ws->facadeDocument()->grammar();
    QVERIFY(!g0.empty());
    QVERIFY(g0.quads.size() >= static_cast<std::size_t>(zoomWindows));
    QRectF near;
    for (int k = 0; k < zoomWindows; ++k)
      for (const auto& p : g0.quads[static_cast<std::size_t>(k)]) near |= QRectF(p.x - 2, p.y - 2, 4, 4);
    ws->view()->fitInView(near, Qt::KeepAspectRatio);
    QApplication::processEvents();
    chooseTool(ws, QStringLiteral("split"));
  }();
  return g0;
}

void FacadeTest::findWindowsOverlayAndUndo() {
  auto w = makeFacadeWindow();
  QVERIFY(openImageAndWait(*w, image_));
  auto* ws = facadeWs(*w);
  QVERIFY(ws);
  FacadeDocument* doc = ws->facadeDocument();
  QVERIFY(doc->lattice().empty());
  QVERIFY(!ws->action(QStringLiteral("resolve"))->isEnabled());
  triggerMenu(*w, QStringLiteral("findWindows"));
  QVERIFY(w->jobRunner()->isBusy());
  QVERIFY2(doc->isLocked(), "the document is locked while the lattice job runs");
  QVERIFY(jobSucceeded(*w));
  const EditableLattice& l = doc->lattice();
  QVERIFY(l.base_tokens.size() > 12);
  QVERIFY(!l.lattices.empty());
  // The synthetic facade has 3 x 4 windows: the best lattice covers most of them.
  QVERIFY2(l.windows.size() >= 8, qPrintable(QString::number(l.windows.size())));
  qInfo("find windows: %zu tokens, %zu edges, %zu lattices, %zu windows; applied in %.1f ms", l.base_tokens.size(),
        l.edges.size(), l.lattices.size(), l.windows.size(), w->jobRunner()->lastApplyMs());
  // The solver's graph is kept for the selected node's E_score heat map.
  QVERIFY(l.graph && l.graph->size() == l.nodeCount());
  // File ▸ Export ▸ lattice.json / grammar.json (the submenu of every export).
  QMenu* file = w->menuBar()->findChild<QMenu*>(QStringLiteral("exportMenu"));
  QVERIFY(file);
  QVERIFY(file->actions().contains(ws->action(QStringLiteral("exportLattice"))));
  QVERIFY(file->actions().contains(ws->action(QStringLiteral("exportGrammar"))));
  QVERIFY(ws->action(QStringLiteral("exportLattice"))->isEnabled());
  QVERIFY(!ws->action(QStringLiteral("exportGrammar"))->isEnabled());  // no parse yet
  // The ranked list shows every lattice, the best selected.
  auto* list = ws->panel()->latticeList();
  QCOMPARE(list->count(), static_cast<int>(l.lattices.size()));
  QCOMPARE(list->currentRow(), 0);
  // One undo step; undo clears, redo restores the same lattice.
  QCOMPARE(doc->undoStack()->count(), 1);
  const auto edges = l.edges;
  // Tokens toggle (the T key in the workspace, the panel check box follows).
  QVERIFY(!doc->showTokens());
  ws->action(QStringLiteral("showTokens"))->trigger();
  QVERIFY(doc->showTokens());
  doc->undoStack()->undo();
  QVERIFY(doc->lattice().empty());
  QCOMPARE(list->count(), 0);
  doc->undoStack()->redo();
  QVERIFY(doc->lattice().edges == edges);
  // Choosing another lattice in the list shows its windows (an undoable view of the result).
  if (list->count() > 1) {
    list->setCurrentRow(1);
    QCOMPARE(doc->lattice().selected, 1);
    doc->undoStack()->undo();
    QCOMPARE(doc->lattice().selected, 0);
  }
}

void FacadeTest::dragCornerMovesQuadOneUndoStep() {
  auto [w, ws, doc] = findWindowsIn(image_);
  QVERIFY(doc);
  fl::ui::ImageView* view = ws->view();
  chooseTool(ws, QStringLiteral("corner"));
  const EditableLattice before = doc->lattice();
  const int node = before.windows.front().node;
  QVERIFY(node >= 0);
  // The top-left corner of the first window's quad, in view pixels.
  const auto tl = before.nodes[static_cast<std::size_t>(node)].quad[0];
  int pickedCorner = -1;
  QCOMPARE(fl::ui::cornerAt(before, QPointF(tl.x, tl.y), 8.0 / view->zoom(), false, -1, &pickedCorner), node);
  const QPoint from = view->mapFromScene(QPointF(tl.x, tl.y));
  const QPoint delta(-9, -6);
  const int steps = doc->undoStack()->count();
  drag(view, from, delta, 6);
  // Exactly the drag distance in image units (the view maps 1 view px to 1/zoom image px).
  const QPointF expected = view->mapToScene(from + delta) - view->mapToScene(from) + QPointF(tl.x, tl.y);
  const auto moved = doc->lattice().nodes[static_cast<std::size_t>(node)].quad[0];
  QVERIFY2(std::abs(moved.x - expected.x()) < 1e-6 && std::abs(moved.y - expected.y()) < 1e-6,
           qPrintable(QStringLiteral("%1,%2 vs %3,%4").arg(moved.x).arg(moved.y).arg(expected.x()).arg(expected.y())));
  QVERIFY(doc->lattice().isEdited(node));
  // The other three corners did not move.
  for (int c = 1; c < 4; ++c)
    QCOMPARE(doc->lattice().nodes[static_cast<std::size_t>(node)].quad[static_cast<std::size_t>(c)],
             before.nodes[static_cast<std::size_t>(node)].quad[static_cast<std::size_t>(c)]);
  QCOMPARE(doc->undoStack()->count(), steps + 1);  // six moves, one undo step
  doc->undoStack()->undo();
  QCOMPARE(doc->lattice().nodes[static_cast<std::size_t>(node)].quad, before.nodes[static_cast<std::size_t>(node)].quad);
  QVERIFY(!doc->lattice().isEdited(node));
  // A second drag of the same corner is a separate step.
  doc->undoStack()->redo();
  drag(view, view->mapFromScene(QPointF(moved.x, moved.y)), QPoint(4, 0), 3);
  QCOMPARE(doc->undoStack()->count(), steps + 2);
}

void FacadeTest::removeAndPinEdgesThenResolve() {
  auto [w, ws, doc] = findWindowsIn(image_);
  QVERIFY(doc);
  fl::ui::ImageView* view = ws->view();
  const EditableLattice start = doc->lattice();
  // Two right edges between windows of the best lattice.
  std::vector<fl::lattice::EdgeRef> rights;
  for (const auto& e : start.edges)
    if (e.dir == fl::lattice::Dir::Right && start.componentOf()[static_cast<std::size_t>(e.from)] == 0) rights.push_back(e);
  QVERIFY(rights.size() >= 2);
  const fl::lattice::EdgeRef gone = rights[0];
  const fl::lattice::EdgeRef pinned = rights[1];

  // Remove edge `gone` by clicking its middle with the Remove Edge tool: it becomes forbidden.
  chooseTool(ws, QStringLiteral("removeEdge"));
  click(view, (centre(start, gone.from) + centre(start, gone.to)) / 2);
  QVERIFY(!doc->lattice().hasEdge(gone));
  QVERIFY(doc->lattice().isForbidden(gone));
  // Remove `pinned` too, then add it back with the Add Edge tool (click the two nodes): pinned.
  click(view, (centre(start, pinned.from) + centre(start, pinned.to)) / 2);
  QVERIFY(!doc->lattice().hasEdge(pinned));
  chooseTool(ws, QStringLiteral("addEdge"));
  const double r = 8.0 / view->zoom();
  const int a = fl::ui::nodeAt(doc->lattice(), centre(start, pinned.to), r, false, -1);
  const int b = fl::ui::nodeAt(doc->lattice(), centre(start, pinned.from), r, false, -1);
  QCOMPARE(a, pinned.to);
  QCOMPARE(b, pinned.from);
  click(view, centre(start, pinned.to));  // right to left: the direction is inferred
  click(view, centre(start, pinned.from));
  QVERIFY(doc->lattice().hasEdge(pinned));
  QVERIFY(doc->lattice().isPinned(pinned));
  QVERIFY(!doc->lattice().isForbidden(pinned));
  QCOMPARE(doc->undoStack()->count(), 4);  // find, remove, remove, add

  // Re-solve from the menu: one job, one undo step, constraints honoured.
  const EditableLattice edited = doc->lattice();
  triggerMenu(*w, QStringLiteral("resolve"));
  QVERIFY(jobSucceeded(*w));
  QCOMPARE(doc->undoStack()->count(), 5);
  const EditableLattice& solved = doc->lattice();
  QVERIFY2(!solved.hasEdge(gone), "a forbidden edge is absent after re-solving");
  QVERIFY2(solved.hasEdge(pinned), "a pinned edge is present after re-solving");
  QVERIFY(solved.isPinned(pinned) && solved.isForbidden(gone));
  QVERIFY(!solved.lattices.empty());
  qInfo("re-solve: %zu edges, %zu windows; graph %.0f ms, MCMC %.0f ms", solved.edges.size(), solved.windows.size(),
        solved.timings_ms.graph, solved.timings_ms.mcmc);
  // A second re-solve lands exactly what the engine's re-solve gives for the same tokens, the
  // same local constraints (the edges away from the edits pinned, engine/lattice/local_resolve.h)
  // and warm start, under the model the lattice was found with (resolveLattice: the learned
  // evidence of the build tree's window model, kept with the lattice).
  {
    const EditableLattice first = solved;
    const fl::lattice::LocalResolveOptions local;
    const fl::lattice::LatticeConstraints c =
        fl::lattice::localResolveConstraints(first.nodeCount(), first.edges, first.constraints, local);
    const fl::lattice::LatticeOptions o = doc->options().lattice;
    fl::lattice::LatticeResult ref =
        fl::lattice::resolveLattice(FacadeDocument::toMat(doc->imagePixels()), first, o, c);
    std::vector<cv::Point2d> before, after;
    for (const auto& n : first.nodes) before.push_back(n.center);
    for (const auto& t : ref.graph.tokens) after.push_back(t.center);
    fl::lattice::dropOverlongEdges(ref.edges, after,
                           fl::lattice::editNeighbourhood(first.nodeCount(), first.edges, first.constraints, local.hops),
                           fl::lattice::edgeSpacing(first.edges, before), first.constraints.pinned, local);
    const EditableLattice want = EditableLattice::fromResult(ref, first.base_tokens, first.constraints, ref.min_lattice_nodes);
    triggerMenu(*w, QStringLiteral("resolve"));
    QVERIFY(jobSucceeded(*w));
    QCOMPARE(doc->undoStack()->count(), 6);
    QVERIFY2(doc->lattice().edges == want.edges, "the editor's re-solve equals the engine's");
    qInfo("re-solve on the cached graph: graph %.0f ms, MCMC %.0f ms", doc->lattice().timings_ms.graph,
          doc->lattice().timings_ms.mcmc);
    doc->undoStack()->undo();
  }
  // Undo restores exactly the edited state, then the original.
  doc->undoStack()->undo();
  QVERIFY(doc->lattice().edges == edited.edges);
  QVERIFY(doc->lattice().constraints.pinned == edited.constraints.pinned);
  for (int i = 0; i < 3; ++i) doc->undoStack()->undo();
  QVERIFY(doc->lattice().edges == start.edges);
  QVERIFY(doc->lattice().constraints.empty());
}

void FacadeTest::addAndDeleteNode() {
  auto [w, ws, doc] = findWindowsIn(image_);
  QVERIFY(doc);
  fl::ui::ImageView* view = ws->view();
  const int n0 = doc->lattice().nodeCount();
  chooseTool(ws, QStringLiteral("addNode"));
  // A rectangle on the wall left of the windows.
  const QPointF tl(6, 40), br(30, 80);
  const QPoint p0 = view->mapFromScene(tl), p1 = view->mapFromScene(br);
  drag(view, p0, p1 - p0, 4);
  QCOMPARE(doc->lattice().nodeCount(), n0 + 1);
  QCOMPARE(doc->lattice().constraints.added_nodes.size(), std::size_t(1));
  const auto q = doc->lattice().nodes.back().quad;
  const QPointF s0 = view->mapToScene(p0), s1 = view->mapToScene(p1);
  QCOMPARE(q[0], cv::Point2d(s0.x(), s0.y()));  // TL
  QCOMPARE(q[2], cv::Point2d(s1.x(), s1.y()));  // BR
  QVERIFY(doc->lattice().isAdded(n0));
  // Delete it with the Delete Node tool.
  chooseTool(ws, QStringLiteral("deleteNode"));
  click(view, (s0 + s1) / 2);
  QVERIFY(doc->lattice().isDeleted(n0));
  // Delete a window node too: its edges go.
  // (Overlapping hypotheses of one window may both be lattice nodes: the smallest under the
  // cursor is the one picked, as drawn highlighted on hover.)
  const int w0 = doc->lattice().windows.front().node;
  QVERIFY(w0 >= 0);
  const int victim = fl::ui::nodeAt(doc->lattice(), centre(doc->lattice(), w0), 8.0 / view->zoom(), false, -1);
  QVERIFY(victim >= 0 && !doc->lattice().isDeleted(victim));
  QVERIFY(doc->lattice().componentOf()[static_cast<std::size_t>(victim)] == 0);
  QVERIFY(std::any_of(doc->lattice().edges.begin(), doc->lattice().edges.end(),
                      [victim](const auto& e) { return e.from == victim || e.to == victim; }));
  click(view, centre(doc->lattice(), w0));
  QVERIFY(doc->lattice().isDeleted(victim));
  for (const auto& e : doc->lattice().edges) QVERIFY(e.from != victim && e.to != victim);
  QCOMPARE(doc->undoStack()->count(), 4);
  for (int i = 0; i < 3; ++i) doc->undoStack()->undo();
  QCOMPARE(doc->lattice().nodeCount(), n0);
  QVERIFY(doc->lattice().constraints.empty());
}

void FacadeTest::parseDragSplitLockAndReparse() {
  auto w = makeFacadeWindow();
  // Zoomed on the first two windows.
  const fl::grammar::EditableParse g0 = parseAndZoomForSplits(*w, 2);
  if (QTest::currentTestFailed()) return;
  auto* ws = facadeWs(*w);
  FacadeDocument* doc = ws->facadeDocument();
  fl::ui::ImageView* view = ws->view();
  QCOMPARE(g0.tree.leafCount(), doc->options().grammar.partitions);
  QCOMPARE(g0.quads.size(), doc->lattice().windows.size());
  QVERIFY(ws->panel()->parseTree()->topLevelItemCount() == 1);
  QVERIFY(!g0.tree.leaf);

  // Drag the root split line of window 0 with the split tool.
  std::vector<fl::grammar::SplitGeometry> splits;
  std::vector<fl::grammar::LeafGeometry> leaves;
  fl::grammar::treeGeometry(g0.tree, splits, leaves);
  const auto& root = splits.front();
  QCOMPARE(root.path, std::string("0"));
  const QTransform t = fl::ui::windowTransform(g0.quads.front());
  const bool vs = root.op == fl::grammar::SplitOp::VSplit;
  const QPointF onLine = vs ? t.map(QPointF(0.5, root.ratio)) : t.map(QPointF(root.ratio, 0.5));
  const fl::ui::SplitHit hit = fl::ui::splitAt(g0, onLine, 8.0 / view->zoom());
  QCOMPARE(hit.window, 0);
  QCOMPARE(hit.path, QStringLiteral("0"));
  const QPoint from = view->mapFromScene(onLine);
  const QPoint delta = vs ? QPoint(0, 4) : QPoint(4, 0);
  const int steps = doc->undoStack()->count();
  drag(view, from, delta, 4);
  QCOMPARE(doc->undoStack()->count(), steps + 1);
  const auto* moved = fl::grammar::findNode(doc->grammar().tree, "0");
  QVERIFY(moved);
  // The ratio moved by the drag distance along the window axis.
  const QPointF u0 = t.inverted().map(view->mapToScene(from));
  const QPointF u1 = t.inverted().map(view->mapToScene(from + delta));
  const double expected = root.ratio + (vs ? u1.y() - u0.y() : u1.x() - u0.x());
  QVERIFY2(std::abs(moved->ratio - expected) < 1e-6, qPrintable(QStringLiteral("%1 vs %2").arg(moved->ratio).arg(expected)));
  QVERIFY(std::abs(moved->ratio - root.ratio) > 1e-3);
  QVERIFY(doc->grammar().isFixed("0"));
  const double lockedRatio = moved->ratio;
  // Shift+drag the same line (in window 1: every window shows the shared tree) away from its
  // axis: the bar gets thicker by the distance dragged, one more undo step.
  const double th0 = moved->thickness;
  const QTransform t1 = fl::ui::windowTransform(g0.quads[1]);
  const QPointF onLine1 = vs ? t1.map(QPointF(0.5, lockedRatio)) : t1.map(QPointF(lockedRatio, 0.5));
  QCOMPARE(fl::ui::splitAt(doc->grammar(), onLine1, 8.0 / view->zoom()).path, QStringLiteral("0"));
  const QPoint from1 = view->mapFromScene(onLine1);
  const QPoint delta1 = vs ? QPoint(0, 3) : QPoint(3, 0);
  drag(view, from1, delta1, 3, Qt::ShiftModifier);
  QCOMPARE(doc->undoStack()->count(), steps + 2);
  const QPointF v0 = t1.inverted().map(view->mapToScene(from1));
  const QPointF v1 = t1.inverted().map(view->mapToScene(from1 + delta1));
  const double a0 = std::abs((vs ? v0.y() : v0.x()) - lockedRatio), a1 = std::abs((vs ? v1.y() : v1.x()) - lockedRatio);
  const auto* thick = fl::grammar::findNode(doc->grammar().tree, "0");
  QVERIFY2(std::abs(thick->thickness - (th0 + a1 - a0)) < 1e-6,
           qPrintable(QStringLiteral("%1 vs %2").arg(thick->thickness).arg(th0 + a1 - a0)));
  QVERIFY(thick->thickness > th0);
  QCOMPARE(thick->ratio, lockedRatio);  // the offset did not move
  const double lockedThickness = thick->thickness;

  // Mark a leaf "no split" by clicking inside it (a leaf of window 1).
  // The largest pane (far from every line).
  const auto& leaf = *std::max_element(leaves.begin(), leaves.end(), [](const auto& a, const auto& b) {
    return a.rect.area() < b.rect.area();
  });
  const QPointF inLeaf = fl::ui::windowTransform(g0.quads[1]).map(
      QPointF(leaf.rect.x + leaf.rect.width / 2, leaf.rect.y + leaf.rect.height / 2));
  QCOMPARE(fl::ui::splitAt(doc->grammar(), inLeaf, 8.0 / view->zoom()).window, -1);
  click(view, inLeaf);
  QVERIFY(doc->grammar().isNoSplitLeaf(leaf.path));
  QCOMPARE(doc->undoStack()->count(), steps + 3);
  const fl::grammar::EditableParse edited = doc->grammar();

  // Re-parse around the locks: the fixed split keeps its offset, the locked leaf stays a leaf.
  triggerMenu(*w, QStringLiteral("reparse"));
  QVERIFY(jobSucceeded(*w));
  QCOMPARE(doc->undoStack()->count(), steps + 4);
  const fl::grammar::EditableParse& g1 = doc->grammar();
  const auto* r1 = fl::grammar::findNode(g1.tree, "0");
  QVERIFY(r1 && !r1->leaf);
  QVERIFY(r1->op == root.op);
  QVERIFY(std::abs(r1->ratio - lockedRatio) < 1e-9);
  const auto* l1 = fl::grammar::findNode(g1.tree, leaf.path);
  QVERIFY2(!l1 || l1->leaf, "the no-split leaf was not split");
  QVERIFY(g1.isFixed("0") && g1.isNoSplitLeaf(leaf.path));
  // Undo restores the edited grammar exactly, then the parse as found.
  QVERIFY2(std::abs(r1->thickness - lockedThickness) < 1e-9, "the fixed split keeps its thickness");
  doc->undoStack()->undo();
  QVERIFY(doc->grammar().toJson() == edited.toJson());
  for (int i = 0; i < 3; ++i) doc->undoStack()->undo();
  QVERIFY(doc->grammar().tree.toJson() == g0.tree.toJson());
  QVERIFY(doc->grammar().constraints.fixed.empty() && doc->grammar().constraints.leaves.empty());
}

// The split editor's add and remove (§6.2): Ctrl+click a pane splits it through the click
// (left/right; Ctrl+Shift: top/bottom), Ctrl+right-click a line removes it; each is one undo
// step that changes the tree and p_w together, and a re-parse keeps the added split.
void FacadeTest::splitEditorAddsAndRemovesSplits() {
  auto w = makeFacadeWindow();
  // Zoomed on window 0.
  const fl::grammar::EditableParse g0 = parseAndZoomForSplits(*w, 1);
  if (QTest::currentTestFailed()) return;
  auto* ws = facadeWs(*w);
  FacadeDocument* doc = ws->facadeDocument();
  fl::ui::ImageView* view = ws->view();
  const int p0 = doc->options().grammar.partitions;
  QCOMPARE(g0.tree.leafCount(), p0);

  // Ctrl+click at 30 % across the largest pane of window 0.
  std::vector<fl::grammar::SplitGeometry> splits;
  std::vector<fl::grammar::LeafGeometry> leaves;
  fl::grammar::treeGeometry(g0.tree, splits, leaves);
  const auto& leaf = *std::max_element(leaves.begin(), leaves.end(), [](const auto& a, const auto& b) {
    return a.rect.area() < b.rect.area();
  });
  const QTransform t = fl::ui::windowTransform(g0.quads.front());
  const QPointF at = t.map(QPointF(leaf.rect.x + 0.3 * leaf.rect.width, leaf.rect.y + 0.5 * leaf.rect.height));
  QCOMPARE(fl::ui::splitAt(g0, at, 8.0 / view->zoom()).window, -1);
  const int steps = doc->undoStack()->count();
  // The ratio the click lands at (the view rounds to its pixels).
  const QPointF clicked = t.inverted().map(view->mapToScene(view->mapFromScene(at)));
  const double expectedRatio = (clicked.x() - leaf.rect.x) / leaf.rect.width;
  click(view, at, Qt::LeftButton, Qt::ControlModifier);
  QCOMPARE(doc->undoStack()->count(), steps + 1);
  const fl::grammar::EditableParse g1 = doc->grammar();
  QCOMPARE(g1.tree.leafCount(), p0 + 1);
  QCOMPARE(doc->options().grammar.partitions, p0 + 1);
  const auto* added = fl::grammar::findNode(g1.tree, leaf.path);
  QVERIFY(added && !added->leaf);
  QVERIFY(added->op == fl::grammar::SplitOp::HSplit);  // a vertical line: left/right panes
  QVERIFY2(std::abs(added->ratio - expectedRatio) < 1e-6 && std::abs(added->ratio - 0.3) < 0.05,
           qPrintable(QStringLiteral("%1 vs %2").arg(added->ratio).arg(expectedRatio)));
  QVERIFY(g1.isFixed(leaf.path));
  QCOMPARE(ws->panel()->parseTree()->topLevelItemCount(), 1);

  // Re-parse around it: the added split is kept where it was put, with p_w + 1 panes.
  triggerMenu(*w, QStringLiteral("reparse"));
  QVERIFY(jobSucceeded(*w));
  const fl::grammar::EditableParse g2 = doc->grammar();
  QCOMPARE(g2.tree.leafCount(), p0 + 1);
  const auto* kept = fl::grammar::findNode(g2.tree, leaf.path);
  QVERIFY(kept && !kept->leaf && kept->op == fl::grammar::SplitOp::HSplit);
  QVERIFY(std::abs(kept->ratio - added->ratio) < 1e-9);

  // Ctrl+right-click the new line (in window 0) removes it: the pane is one leaf again.
  std::vector<fl::grammar::SplitGeometry> s2;
  std::vector<fl::grammar::LeafGeometry> l2;
  fl::grammar::treeGeometry(g2.tree, s2, l2);
  const auto line = std::find_if(s2.begin(), s2.end(), [&](const auto& s) { return s.path == leaf.path; });
  QVERIFY(line != s2.end());
  const QPointF onLine = t.map(QPointF(line->region.x + line->ratio * line->region.width,
                                       line->region.y + 0.5 * line->region.height));
  QCOMPARE(fl::ui::splitAt(g2, onLine, 8.0 / view->zoom()).path, QString::fromStdString(leaf.path));
  click(view, onLine, Qt::RightButton, Qt::ControlModifier);
  QCOMPARE(doc->undoStack()->count(), steps + 3);
  QCOMPARE(doc->grammar().tree.leafCount(), p0);
  QCOMPARE(doc->options().grammar.partitions, p0);
  const auto* gone = fl::grammar::findNode(doc->grammar().tree, leaf.path);
  QVERIFY(gone && gone->leaf);
  QVERIFY(!doc->grammar().isFixed(leaf.path));

  // Undo brings the split and p_w back together; undo twice more restores the first parse.
  doc->undoStack()->undo();
  QCOMPARE(doc->grammar().tree.leafCount(), p0 + 1);
  QCOMPARE(doc->options().grammar.partitions, p0 + 1);
  doc->undoStack()->undo();
  doc->undoStack()->undo();
  QVERIFY(doc->grammar().tree.toJson() == g0.tree.toJson());
  QCOMPARE(doc->options().grammar.partitions, p0);
}

void FacadeTest::saveReloadAutosaveAndExport() {
  const QString project = tmp_.filePath(QStringLiteral("facade.facadelab"));
  const QString autosave = fl::ui::Autosaver::autosavePathFor(QFileInfo(project).absoluteFilePath());
  EditableLattice saved;
  fl::grammar::EditableParse savedGrammar;
  {
    auto [w, ws, doc] = findWindowsIn(image_);
    QVERIFY(doc);
    // An edit of each kind the project must keep: a forbidden edge, a moved corner, a lock.
    chooseTool(ws, QStringLiteral("removeEdge"));
    const auto e = doc->lattice().edges.front();
    click(ws->view(), (centre(doc->lattice(), e.from) + centre(doc->lattice(), e.to)) / 2);
    QVERIFY(doc->lattice().isForbidden(e) || !doc->lattice().constraints.forbidden.empty());
    doc->undoStack()->push(new fl::ui::ChangeLatticeCommand(
        doc, fl::lattice::withCornerMoved(doc->lattice(), doc->lattice().windows.back().node, 2, {200.5, 150.25}), "corner"));
    ws->parseWindows();
    QVERIFY(w->waitForJobs(60000));
    QVERIFY(!doc->grammar().empty());
    doc->undoStack()->push(new fl::ui::ChangeGrammarCommand(doc, fl::grammar::withSplitMoved(doc->grammar(), "0", 0.4), "split"));
    QVERIFY(w->saveProjectAs(project));
    saved = doc->lattice();
    savedGrammar = doc->grammar();
    // Exports (atomic writes) in the issue schemas.
    const QString lj = tmp_.filePath(QStringLiteral("lattice.json")), gj = tmp_.filePath(QStringLiteral("grammar.json"));
    QVERIFY(ws->exportLattice(lj));
    QVERIFY(ws->exportGrammar(gj));
    QFile lf(lj), gf(gj);
    QVERIFY(lf.open(QIODevice::ReadOnly) && gf.open(QIODevice::ReadOnly));
    const auto lat = nlohmann::json::parse(lf.readAll().toStdString());
    const auto gram = nlohmann::json::parse(gf.readAll().toStdString());
    QCOMPARE(lat["edges"].size(), saved.edges.size());
    QCOMPARE(lat["nodes"].size(), static_cast<std::size_t>(saved.nodeCount()));
    QCOMPARE(lat["windows"].size(), saved.windows.size());
    QCOMPARE(lat["constraints"]["forbidden"].size(), saved.constraints.forbidden.size());
    QCOMPARE(gram["windows"].size(), savedGrammar.quads.size());
    QVERIFY(gram["rules"].size() >= 1);
    QCOMPARE(gram["rules"][0]["ratio"].get<double>(), 0.4);
    QVERIFY(!ws->exportLattice(image_ + QStringLiteral("/lattice.json")));  // parent is a file
    QVERIFY(!w->lastError().isEmpty());
  }
  // Reopen: lattice, edits and grammar restored.
  {
    auto w = makeFacadeWindow();
    QVERIFY(openAndWait(*w, project));
    FacadeDocument* doc = facadeWs(*w)->facadeDocument();
    QVERIFY(doc->hasImage());
    QVERIFY(doc->lattice().edges == saved.edges);
    QVERIFY(doc->lattice().constraints.toJson() == saved.constraints.toJson());
    QCOMPARE(doc->lattice().nodes.size(), saved.nodes.size());
    QCOMPARE(doc->lattice().windows.size(), saved.windows.size());
    QVERIFY(doc->grammar().toJson() == savedGrammar.toJson());
    QVERIFY(!w->isWindowModified());
    // Re-solve works on the restored state (tokens came back with the project).
    facadeWs(*w)->resolve();
    QVERIFY(jobSucceeded(*w));
    for (const auto& f : saved.constraints.forbidden) QVERIFY(!doc->lattice().hasEdge(f));
  }
  // An unsaved edit survives a crash through the autosave.
  {
    auto o = testOptions();
    o.autosaveIntervalMs = 200;
    auto w = makeFacadeWindow(o);
    QVERIFY(openAndWait(*w, project));
    FacadeDocument* doc = facadeWs(*w)->facadeDocument();
    doc->undoStack()->push(new fl::ui::ChangeLatticeCommand(doc, fl::lattice::withNodeAdded(doc->lattice(), {cv::Point2d(5, 5), cv::Point2d(5, 25), cv::Point2d(25, 25), cv::Point2d(25, 5)}), "add"));
    QTRY_VERIFY_WITH_TIMEOUT(QFile::exists(autosave), 5000);
  }
  auto w = makeFacadeWindow(recoveringOptions());
  QVERIFY(openAndWait(*w, project));
  FacadeDocument* doc = facadeWs(*w)->facadeDocument();
  QCOMPARE(doc->lattice().constraints.added_nodes.size(), saved.constraints.added_nodes.size() + 1);
  QVERIFY(doc->grammar().toJson() == savedGrammar.toJson());
}

void FacadeTest::blankWallAndNoImageReportClearly() {
  auto w = makeFacadeWindow();
  w->setWorkspace(QStringLiteral("facade"));
  auto* ws = facadeWs(*w);
  // No image: the actions are disabled and calling them says why.
  QVERIFY(!ws->action(QStringLiteral("findWindows"))->isEnabled());
  QVERIFY(!ws->findWindows());
  QVERIFY2(w->lastError().contains(QStringLiteral("No facade image")), qPrintable(w->lastError()));
  // A blank wall: no tokens -> a clear message, nothing applied, nothing lost.
  const QString blank = tmp_.filePath(QStringLiteral("blank.png"));
  QVERIFY(cv::imwrite(blank.toStdString(), cv::Mat(240, 320, CV_8UC3, cv::Scalar(150, 160, 170))));
  QVERIFY(openImageAndWait(*w, blank));
  FacadeDocument* doc = ws->facadeDocument();
  const int steps = doc->undoStack()->count();
  triggerMenu(*w, QStringLiteral("findWindows"));
  QVERIFY(w->waitForJobs(60000));
  QVERIFY2(w->lastError().contains(QStringLiteral("no tokens")), qPrintable(w->lastError()));
  QVERIFY(doc->lattice().empty());
  QCOMPARE(doc->undoStack()->count(), steps);
  QVERIFY(doc->hasImage());
  // Parsing needs windows.
  QVERIFY(!ws->parseWindows());
  QVERIFY2(w->lastError().contains(QStringLiteral("at least 2")), qPrintable(w->lastError()));
  // A tiny image: the engine's message reaches the user; the document keeps its image.
  const QString tiny = tmp_.filePath(QStringLiteral("tiny.png"));
  QVERIFY(cv::imwrite(tiny.toStdString(), cv::Mat(8, 8, CV_8UC3, cv::Scalar(10, 20, 30))));
  QVERIFY(openImageAndWait(*w, tiny));
  QVERIFY(ws->findWindows());
  QVERIFY(w->waitForJobs(60000));
  QCOMPARE(w->jobRunner()->lastOutcome(), fl::ui::JobRunner::Outcome::Failed);
  QVERIFY2(w->jobRunner()->lastMessage().contains(QStringLiteral("8x8")), qPrintable(w->jobRunner()->lastMessage()));
  QVERIFY(doc->hasImage());
  QVERIFY(!doc->isLocked());
}

void FacadeTest::cancelFindWindowsLeavesDocument() {
  auto w = makeFacadeWindow();
  QVERIFY(openImageAndWait(*w, image_));
  auto* ws = facadeWs(*w);
  FacadeDocument* doc = ws->facadeDocument();
  QVERIFY(ws->findWindows());
  w->jobRunner()->cancel();
  QVERIFY(w->waitForJobs(60000));
  QCOMPARE(w->jobRunner()->lastOutcome(), fl::ui::JobRunner::Outcome::Cancelled);
  QVERIFY(doc->lattice().empty());
  QCOMPARE(doc->undoStack()->count(), 0);
  QVERIFY(!doc->isLocked());
  QVERIFY(ws->action(QStringLiteral("findWindows"))->isEnabled());
}

// The panel's Edge coverage option (beyond §5.3.1; 10 by default, 0 = off) reaches the tokenizer: the
// tokens carry their measured coverage; one undo step; saved in the project and restored.
void FacadeTest::edgeCoverageOptionRanksAndPersists() {
  const QString project = tmp_.filePath(QStringLiteral("coverage.facadelab"));
  {
    auto w = makeFacadeWindow();
    QVERIFY(openImageAndWait(*w, image_));
    auto* ws = facadeWs(*w);
    FacadeDocument* doc = ws->facadeDocument();
    // Edge coverage ranks the thesis's rectangle tokens: the learned ones (the default) have none.
    chooseTokenizer(ws, fl::lattice::TokenizerKind::Rectangles);
    auto* cov = ws->panel()->findChild<QSpinBox*>(QStringLiteral("latticeEdgeCoverage"));
    QVERIFY(cov);
    QCOMPARE(cov->value(), 10);  // the default (tokenizers.h)
    triggerMenu(*w, QStringLiteral("findWindows"));
    QVERIFY(jobSucceeded(*w));
    const EditableLattice& l = doc->lattice();
    int measured = 0;
    for (const auto& t : l.base_tokens) {
      QVERIFY(t.coverage >= 0.0 && t.coverage <= 1.0);
      measured += t.coverage < 1.0;
    }
    qInfo("edge coverage 10: %zu tokens (%d below full coverage), %zu windows", l.base_tokens.size(), measured,
          l.windows.size());
    QVERIFY(measured > 0);
    QVERIFY2(l.windows.size() >= 8, qPrintable(QString::number(l.windows.size())));
    cov->setValue(0);  // off: the thesis's ranking, coverage not measured
    QCOMPARE(cov->text(), QStringLiteral("off"));
    QCOMPARE(doc->options().lattice.rectangles.coverage_threshold, 0.0);
    triggerMenu(*w, QStringLiteral("findWindows"));
    QVERIFY(w->waitForJobs(60000));
    for (const auto& t : doc->lattice().base_tokens) QCOMPARE(t.coverage, 1.0);
    QVERIFY(w->saveProjectAs(project));
  }
  {
    auto w = makeFacadeWindow();
    QVERIFY(openAndWait(*w, project));
    auto* ws = facadeWs(*w);
    QCOMPARE(ws->facadeDocument()->options().lattice.rectangles.coverage_threshold, 0.0);  // saved off
    // The stored tokenizer is kept, not replaced by the learned default.
    QVERIFY(ws->facadeDocument()->options().lattice.tokenizer == fl::lattice::TokenizerKind::Rectangles);
    QCOMPARE(ws->panel()->findChild<QSpinBox*>(QStringLiteral("latticeEdgeCoverage"))->value(), 0);
  }
}

// With the shipped window model (resources/models/windows.onnx, found by findWindowModel as
// `facadelab-cli lattice` finds it), a new document's tokenizer is the learned one, offered by
// the Options panel, and Find Windows finds a lattice on the learned tokens: exactly those of the
// engine's discoverLattice with that model.
void FacadeTest::findWindowsUsesLearnedEvidence() {
  const auto modelPath = fl::lattice::findWindowModel();
  QVERIFY2(modelPath.has_value(), "resources/models/windows.onnx is part of the source tree");
  const QString project = tmp_.filePath(QStringLiteral("learned.facadelab"));
  {
    auto w = makeFacadeWindow();
    QVERIFY(openImageAndWait(*w, image_));
    auto* ws = facadeWs(*w);
    FacadeDocument* doc = ws->facadeDocument();
    QVERIFY(doc->options().lattice.tokenizer == fl::lattice::TokenizerKind::Learned);
    QVERIFY(!doc->options().lattice.window_model);  // loaded by Find Windows, not by the document
    auto* box = ws->panel()->findChild<QComboBox*>(QStringLiteral("latticeTokenizer"));
    QVERIFY(box);
    QCOMPARE(box->currentText(), QString::fromStdString(fl::lattice::toString(fl::lattice::TokenizerKind::Learned)));
    triggerMenu(*w, QStringLiteral("findWindows"));
    QVERIFY(jobSucceeded(*w));
    const EditableLattice& l = doc->lattice();
    qInfo("learned evidence: %zu tokens, %zu lattices, %zu windows", l.base_tokens.size(), l.lattices.size(),
          l.windows.size());
    QVERIFY(!l.lattices.empty());
    QVERIFY2(l.windows.size() >= 5, qPrintable(QString::number(l.windows.size())));
    QVERIFY(l.kind == fl::lattice::TokenKind::Quad);
    // The engine's learned path on the same image and options gives the same tokens.
    fl::lattice::LatticeOptions o = doc->options().lattice;
    o.window_model = fl::lattice::WindowModel::load(*modelPath);
    const fl::lattice::LatticeResult ref = fl::lattice::discoverLattice(FacadeDocument::toMat(doc->imagePixels()), o);
    QCOMPARE(l.base_tokens.size(), static_cast<std::size_t>(ref.tokens));
    for (std::size_t i = 0; i < l.base_tokens.size(); ++i)
      for (int k = 0; k < 4; ++k) {
        QVERIFY(std::abs(l.base_tokens[i].quad[k].x - ref.graph.tokens[i].quad[k].x) < 1e-6);
        QVERIFY(std::abs(l.base_tokens[i].quad[k].y - ref.graph.tokens[i].quad[k].y) < 1e-6);
      }
    QCOMPARE(l.windows.size(), ref.windows.size());
    // Re-solve runs with the learned tokenizer chosen (its model is supplied the same way).
    triggerMenu(*w, QStringLiteral("resolve"));
    QVERIFY(jobSucceeded(*w));
    QVERIFY(w->saveProjectAs(project));
  }
  {
    auto w = makeFacadeWindow();
    QVERIFY(openAndWait(*w, project));
    QVERIFY(facadeWs(*w)->facadeDocument()->options().lattice.tokenizer == fl::lattice::TokenizerKind::Learned);
  }
}

QTEST_MAIN(FacadeTest)
#include "facade_test.moc"
