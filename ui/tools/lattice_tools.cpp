#include "ui/tools/lattice_tools.h"

#include <cmath>
#include <limits>

#include <QKeyEvent>
#include <QLineF>
#include <QPolygonF>

#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"

namespace fl::ui {


namespace {

QPolygonF poly(const lattice::Token& t) {
  QPolygonF p;
  for (const auto& c : t.quad) p << QPointF(c.x, c.y);
  return p;
}

double area(const lattice::Token& t) {
  const QRectF r = poly(t).boundingRect();
  return r.width() * r.height();
}

double segmentDistance(const QPointF& p, const QPointF& a, const QPointF& b) {
  const QPointF ab = b - a;
  const double len2 = QPointF::dotProduct(ab, ab);
  const double t = len2 > 0 ? std::clamp(QPointF::dotProduct(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return QLineF(p, a + t * ab).length();
}

void push(FacadeDocument* doc, lattice::EditableLattice l, const QString& text, const QString& key = {}) {
  doc->undoStack()->push(new ChangeLatticeCommand(doc, std::move(l), text, key));
}

}  // namespace

bool isDisplayedNode(const lattice::EditableLattice& l, int i, bool showTokens, int selected) {
  if (i < 0 || i >= l.nodeCount() || l.isDeleted(i)) return false;
  if (showTokens || i == selected || l.isAdded(i) || l.isEdited(i)) return true;
  for (const auto& e : l.edges)
    if (e.from == i || e.to == i) return true;
  return false;
}

// Picking tiers, as the overlay draws them: 0 the selected lattice's nodes and the nodes the user
// is working on (edited, added, or an end of a pinned/forbidden edge — after removing an edge its
// ends may have left every lattice, yet they are what the next click means), 1 other lattices'
// nodes, 2 other displayed nodes, 3 hidden tokens. Overlapping hypotheses (a pane and its window
// share a corner) are common, so a lower tier always wins.
static std::vector<int> pickTiers(const lattice::EditableLattice& l, bool showTokens, int selected) {
  const std::vector<int> comp = l.componentOf();
  std::vector<int> t(static_cast<std::size_t>(l.nodeCount()), 3);
  for (int i = 0; i < l.nodeCount(); ++i) {
    const int c = comp[static_cast<std::size_t>(i)];
    if (c >= 0) t[static_cast<std::size_t>(i)] = c == l.selected ? 0 : 1;
    else if (l.isAdded(i) || l.isEdited(i)) t[static_cast<std::size_t>(i)] = 0;
    else if (isDisplayedNode(l, i, showTokens, selected)) t[static_cast<std::size_t>(i)] = 2;
  }
  auto touch = [&](const std::vector<lattice::EdgeRef>& edges) {
    for (const auto& e : edges)
      for (int i : {e.from, e.to})
        if (i >= 0 && i < l.nodeCount()) t[static_cast<std::size_t>(i)] = 0;
  };
  touch(l.constraints.pinned);
  touch(l.constraints.forbidden);
  return t;
}

int nodeAt(const lattice::EditableLattice& l, const QPointF& pos, double radius, bool showTokens, int selected) {
  // Tiers, as the overlay draws them: the selected lattice's nodes, other lattices' nodes, other
  // displayed nodes, then any token (a hidden hypothesis the user points at). Within a tier a
  // quad containing `pos` wins (see below), else the nearest centre within `radius`.
  const std::vector<int> tiers = pickTiers(l, showTokens, selected);
  auto tier = [&](int i) { return tiers[static_cast<std::size_t>(i)]; };
  int best = -1;
  double bestKey = std::numeric_limits<double>::infinity();
  for (int i = 0; i < l.nodeCount(); ++i) {
    if (l.isDeleted(i)) continue;
    const lattice::Token& t = l.nodes[static_cast<std::size_t>(i)];
    double key;
    if (poly(t).containsPoint(pos, Qt::OddEvenFill)) {
      // Among the quads containing `pos`, the one whose centre is nearest relative to its size;
      // ties (a pane centred in its window) go to the smaller quad. Within one lattice quads no
      // longer overlap (the engine cuts the weaker of two overlapping nodes, B_ovl, so a skewed
      // duplicate of a window never shares its lattice): this key ranks the quads of one tier
      // that are not in one lattice — the user's added/edited quads over a window, windows of
      // different lattices, unlinked hypotheses (panes, railings, skewed variants).
      const double a = std::max(area(t), 1e-9);
      key = QLineF(pos, QPointF(t.center.x, t.center.y)).length() / std::sqrt(a) + 1e-9 * a;
    } else {
      const double d = QLineF(pos, QPointF(t.center.x, t.center.y)).length();
      if (d > radius) continue;
      key = 1e12 + d;
    }
    key += 1e15 * tier(i);
    if (key < bestKey) {
      bestKey = key;
      best = i;
    }
  }
  return best;
}

int cornerAt(const lattice::EditableLattice& l, const QPointF& pos, double radius, bool showTokens, int selected,
             int* corner) {
  // The nearest displayed corner within `radius`, lower picking tiers first (see pickTiers).
  const std::vector<int> tiers = pickTiers(l, showTokens, selected);
  int best = -1;
  double bestKey = std::numeric_limits<double>::infinity();
  for (int i = 0; i < l.nodeCount(); ++i) {
    if (!isDisplayedNode(l, i, showTokens, selected)) continue;
    const auto& q = l.nodes[static_cast<std::size_t>(i)].quad;
    for (int c = 0; c < 4; ++c) {
      const double d = QLineF(pos, QPointF(q[static_cast<std::size_t>(c)].x, q[static_cast<std::size_t>(c)].y)).length();
      if (d > radius) continue;
      const double key = d + 1e9 * tiers[static_cast<std::size_t>(i)];
      if (key < bestKey) {
        bestKey = key;
        best = i;
        if (corner) *corner = c;
      }
    }
  }
  return best;
}

std::optional<lattice::EdgeRef> edgeAt(const lattice::EditableLattice& l, const QPointF& pos, double radius) {
  std::optional<lattice::EdgeRef> best;
  const int n = l.nodeCount();
  const std::vector<int> comp = l.componentOf();
  // Edges of the selected lattice first, then other lattices', then the rest (as drawn).
  double bestD = std::numeric_limits<double>::infinity();
  for (const auto& e : l.edges) {
    if (e.from >= n || e.to >= n) continue;
    const auto& a = l.nodes[static_cast<std::size_t>(e.from)].center;
    const auto& b = l.nodes[static_cast<std::size_t>(e.to)].center;
    const double d = segmentDistance(pos, {a.x, a.y}, {b.x, b.y});
    if (d > radius) continue;
    const int c = comp[static_cast<std::size_t>(e.from)];
    const double key = d + 1e9 * (c == l.selected ? 0 : c >= 0 ? 1 : 2);
    if (key < bestD) {
      bestD = key;
      best = e;
    }
  }
  return best;
}

// --- CornerTool ------------------------------------------------------------------------------

CornerTool::CornerTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(QStringLiteral("corner"), tr("Edit Quads"), QStringLiteral("Q"), doc, overlay, view, parent) {}

QString CornerTool::statusTip() const {
  return tr("Drag a corner of a window quad to correct it; click a quad to select it, Delete removes it");
}

void CornerTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  (void)mods;
  if (button != Qt::LeftButton) return;
  const lattice::EditableLattice& l = doc_->lattice();
  int c = -1;
  node_ = cornerAt(l, pos, pickRadius(), doc_->showTokens(), doc_->selectedNode(), &c);
  corner_ = c;
  moved_ = false;
  if (node_ >= 0) {
    ++serial_;
    pressPos_ = pos;
    const auto& p = l.nodes[static_cast<std::size_t>(node_)].quad[static_cast<std::size_t>(corner_)];
    startCorner_ = QPointF(p.x, p.y);
    doc_->setSelectedNode(node_);
    return;
  }
  doc_->setSelectedNode(nodeAt(l, pos, pickRadius(), doc_->showTokens(), doc_->selectedNode()));
}

void CornerTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  if (node_ >= 0 && (buttons & Qt::LeftButton)) {
    // The corner moves by the drag distance (not to the cursor: no jump on press).
    const QPointF p = startCorner_ + (pos - pressPos_);
    moved_ = true;
    push(doc_, withCornerMoved(doc_->lattice(), node_, corner_, {p.x(), p.y()}), tr("Move quad corner"),
         QStringLiteral("corner-%1").arg(serial_));
    overlay_->setHoverCorner(node_, corner_);
    return;
  }
  int c = -1;
  const int n = cornerAt(doc_->lattice(), pos, pickRadius(), doc_->showTokens(), doc_->selectedNode(), &c);
  overlay_->setHoverCorner(n, c);
}

void CornerTool::mouseReleased(const QPointF& pos, Qt::MouseButton button) {
  if (button == Qt::LeftButton && node_ >= 0 && moved_ && pos != pressPos_) {
    const QPointF p = startCorner_ + (pos - pressPos_);
    push(doc_, withCornerMoved(doc_->lattice(), node_, corner_, {p.x(), p.y()}), tr("Move quad corner"),
         QStringLiteral("corner-%1").arg(serial_));
  }
  node_ = corner_ = -1;
}

bool CornerTool::keyPressed(QKeyEvent* event) {
  if ((event->key() == Qt::Key_Delete || event->key() == Qt::Key_Backspace) && doc_->selectedNode() >= 0) {
    const int n = doc_->selectedNode();
    doc_->setSelectedNode(-1);
    push(doc_, withNodeDeleted(doc_->lattice(), n), tr("Delete node"));
    return true;
  }
  return false;
}

// --- AddEdgeTool -----------------------------------------------------------------------------

AddEdgeTool::AddEdgeTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(QStringLiteral("addEdge"), tr("Add Edge"), QStringLiteral("E"), doc, overlay, view, parent) {}

QString AddEdgeTool::statusTip() const {
  return tr("Click two nodes to link them with a pinned edge (the direction follows their positions); Esc cancels");
}

void AddEdgeTool::deactivate() {
  source_ = -1;
  FacadeTool::deactivate();
}

void AddEdgeTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  (void)mods;
  if (button == Qt::RightButton) {
    source_ = -1;
    overlay_->setEdgeSource(-1);
    return;
  }
  const int n = nodeAt(doc_->lattice(), pos, pickRadius(), doc_->showTokens(), doc_->selectedNode());
  if (n < 0) {
    tellUser(source_ < 0 ? tr("Add Edge: no node here — click a window's node (a dot), then a second one")
                         : tr("Add Edge: no node here — click the second node to link (Esc cancels)"));
    return;
  }
  if (source_ < 0 || source_ == n) {
    source_ = source_ == n ? -1 : n;
    overlay_->setEdgeSource(source_);
    return;
  }
  const int a = source_;
  source_ = -1;
  overlay_->setEdgeSource(-1);
  push(doc_, withEdgeAdded(doc_->lattice(), a, n), tr("Add pinned edge"));
}

void AddEdgeTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  (void)buttons;
  overlay_->setHoverNode(nodeAt(doc_->lattice(), pos, pickRadius(), doc_->showTokens(), doc_->selectedNode()));
}

bool AddEdgeTool::keyPressed(QKeyEvent* event) {
  if (event->key() == Qt::Key_Escape && source_ >= 0) {
    source_ = -1;
    overlay_->setEdgeSource(-1);
    return true;
  }
  return false;
}

// --- RemoveEdgeTool --------------------------------------------------------------------------

RemoveEdgeTool::RemoveEdgeTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(QStringLiteral("removeEdge"), tr("Remove Edge"), QStringLiteral("X"), doc, overlay, view,
                 parent) {}

QString RemoveEdgeTool::statusTip() const {
  return tr("Click an edge to remove it; it stays forbidden when re-solving (red dashed)");
}

void RemoveEdgeTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  (void)mods;
  if (button != Qt::LeftButton) return;
  if (const auto e = edgeAt(doc_->lattice(), pos, pickRadius())) {
    overlay_->setHoverEdge(std::nullopt);
    push(doc_, withEdgeRemoved(doc_->lattice(), *e), tr("Remove edge"));
  } else {
    tellUser(tr("Remove Edge: no edge here — click on a line between two windows (it highlights under the cursor)"));
  }
}

void RemoveEdgeTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  (void)buttons;
  overlay_->setHoverEdge(edgeAt(doc_->lattice(), pos, pickRadius()));
}

// --- AddNodeTool -----------------------------------------------------------------------------

AddNodeTool::AddNodeTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : RectangleTool(QStringLiteral("addNode"), tr("Add Node"), QStringLiteral("N"), doc, overlay, view, parent) {}

QString AddNodeTool::statusTip() const { return tr("Drag a rectangle around a window the tokenizer missed"); }

void AddNodeTool::rectangleDrawn(const QRectF& r) {
  if (r.width() < 3 || r.height() < 3) {  // a click, not a rectangle
    tellUser(tr("Add Node needs a drag: press on a corner of the missed window, drag to the opposite corner, "
                "release"));
    return;
  }
  const Quad q = {cv::Point2d(r.left(), r.top()), cv::Point2d(r.left(), r.bottom()),
                  cv::Point2d(r.right(), r.bottom()), cv::Point2d(r.right(), r.top())};
  lattice::EditableLattice l = withNodeAdded(doc_->lattice(), q);
  const int id = l.nodeCount() - 1;
  push(doc_, std::move(l), tr("Add node"));
  doc_->setSelectedNode(id);
}

// --- LikeThisTool ----------------------------------------------------------------------------

LikeThisTool::LikeThisTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : RectangleTool(QStringLiteral("likeThis"), tr("Windows Like This"), QStringLiteral("L"), doc, overlay, view,
                    parent) {}

QString LikeThisTool::statusTip() const {
  return tr("Drag a box around one window: every window like it is found and added to the lattice (one undo step)");
}

void LikeThisTool::rectangleDrawn(const QRectF& r) {
  if (r.width() < 4 || r.height() < 4) {  // a click, not a box
    tellUser(tr("Windows Like This needs a drag: press on one corner of a window, drag to the opposite corner, "
                "release"));
    return;
  }
  if (!doc_->hasImage()) {
    tellUser(tr("No facade image: open one first"));
    return;
  }
  Q_EMIT windowDrawn(r);
}

// --- DeleteNodeTool --------------------------------------------------------------------------

DeleteNodeTool::DeleteNodeTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(QStringLiteral("deleteNode"), tr("Delete Node"), QStringLiteral("D"), doc, overlay, view,
                 parent) {}

QString DeleteNodeTool::statusTip() const {
  return tr("Click a node to delete it: it keeps no edges when re-solving");
}

void DeleteNodeTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  (void)mods;
  if (button != Qt::LeftButton) return;
  const int n = nodeAt(doc_->lattice(), pos, pickRadius(), doc_->showTokens(), doc_->selectedNode());
  if (n < 0) {
    tellUser(tr("Delete Node: no node here — click inside a window's quad"));
    return;
  }
  if (doc_->selectedNode() == n) doc_->setSelectedNode(-1);
  overlay_->setHoverNode(-1);
  push(doc_, withNodeDeleted(doc_->lattice(), n), tr("Delete node"));
}

void DeleteNodeTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  (void)buttons;
  overlay_->setHoverNode(nodeAt(doc_->lattice(), pos, pickRadius(), doc_->showTokens(), doc_->selectedNode()));
}

}  // namespace fl::ui
