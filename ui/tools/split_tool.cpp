#include "ui/tools/split_tool.h"

#include <algorithm>
#include <cmath>

#include <QToolTip>

#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"

namespace fl::ui {


namespace {

const grammar::SplitGeometry* splitByPath(const std::vector<grammar::SplitGeometry>& s, const std::string& path) {
  for (const auto& g : s)
    if (g.path == path) return &g;
  return nullptr;
}

}  // namespace

SplitHit splitAt(const grammar::EditableParse& g, const QPointF& pos, double radius) {
  SplitHit best;
  if (g.empty()) return best;
  std::vector<grammar::SplitGeometry> splits;
  std::vector<grammar::LeafGeometry> leaves;
  grammar::treeGeometry(g.tree, splits, leaves);
  double bestD = radius;
  for (std::size_t k = 0; k < g.quads.size(); ++k) {
    const QTransform t = windowTransform(g.quads[k]);
    bool invertible = false;
    const QTransform inv = t.inverted(&invertible);
    if (!invertible) continue;
    const QPointF u = inv.map(pos);
    if (u.x() < -0.05 || u.x() > 1.05 || u.y() < -0.05 || u.y() > 1.05) continue;
    for (const auto& s : splits) {
      const cv::Rect2d& r = s.region;
      const bool vs = s.op == grammar::SplitOp::VSplit;
      const QLineF axis = vs ? QLineF(r.x, r.y + s.ratio * r.height, r.x + r.width, r.y + s.ratio * r.height)
                             : QLineF(r.x + s.ratio * r.width, r.y, r.x + s.ratio * r.width, r.y + r.height);
      // Distance in image units from pos to the mapped line segment.
      const QLineF m = t.map(axis);
      const QPointF ab = m.p2() - m.p1();
      const double len2 = QPointF::dotProduct(ab, ab);
      const double tt = len2 > 0 ? std::clamp(QPointF::dotProduct(pos - m.p1(), ab) / len2, 0.0, 1.0) : 0.0;
      const double d = QLineF(pos, m.p1() + tt * ab).length();
      if (d <= bestD) {
        bestD = d;
        best = {static_cast<int>(k), QString::fromStdString(s.path), d};
      }
    }
  }
  return best;
}

SplitHit leafAt(const grammar::EditableParse& g, const QPointF& pos) {
  if (g.empty()) return {};
  std::vector<grammar::SplitGeometry> splits;
  std::vector<grammar::LeafGeometry> leaves;
  grammar::treeGeometry(g.tree, splits, leaves);
  for (std::size_t k = 0; k < g.quads.size(); ++k) {
    bool invertible = false;
    const QPointF u = windowTransform(g.quads[k]).inverted(&invertible).map(pos);
    if (!invertible) continue;
    for (const auto& l : leaves)
      if (u.x() >= l.rect.x && u.x() <= l.rect.x + l.rect.width && u.y() >= l.rect.y &&
          u.y() <= l.rect.y + l.rect.height)
        return {static_cast<int>(k), QString::fromStdString(l.path), 0.0};
  }
  return {};
}

SplitTool::SplitTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(QStringLiteral("split"), tr("Edit Splits"), QStringLiteral("S"), doc, overlay, view, parent) {}

QString SplitTool::statusTip() const {
  return tr("Drag a split line to fix its offset (all windows follow), Shift+drag to change its "
            "thickness; click a pane to mark it \"no split\"; Ctrl+click a pane to split it "
            "left/right (Ctrl+Shift+click: top/bottom); right-click a line to unlock it, "
            "Ctrl+right-click to remove it");
}

void SplitTool::pushTreeEdit(const grammar::EditableParse& edited, const QString& text) {
  // The tree and p_w change together (the parser keeps p_w leaves, §6.2): one undo step.
  auto* step = new QUndoCommand(text);
  new ChangeGrammarCommand(doc_, edited, text, {}, step);
  FacadeOptions o = doc_->options();
  o.grammar.partitions = edited.tree.leafCount();
  new SetFacadeOptionsCommand(doc_, o, text, {}, step);
  doc_->undoStack()->push(step);
}

double SplitTool::ratioAt(const QPointF& pos) const {
  const grammar::EditableParse& g = doc_->grammar();
  if (window_ < 0 || window_ >= static_cast<int>(g.quads.size())) return 0.0;
  std::vector<grammar::SplitGeometry> splits;
  std::vector<grammar::LeafGeometry> leaves;
  grammar::treeGeometry(g.tree, splits, leaves);
  const grammar::SplitGeometry* s = splitByPath(splits, path_.toStdString());
  if (!s) return 0.0;
  bool invertible = false;
  const QPointF u = windowTransform(g.quads[static_cast<std::size_t>(window_)]).inverted(&invertible).map(pos);
  const cv::Rect2d& r = s->region;
  return s->op == grammar::SplitOp::VSplit ? (u.y() - r.y) / std::max(1e-9, r.height)
                                      : (u.x() - r.x) / std::max(1e-9, r.width);
}

void SplitTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  const grammar::EditableParse& g = doc_->grammar();
  if (g.empty()) return;
  const SplitHit hit = splitAt(g, pos, pickRadius());
  if (button == Qt::RightButton && (mods & Qt::ControlModifier)) {
    if (hit.window < 0) return;
    const grammar::EditableParse edited = withSplitRemoved(g, hit.path.toStdString());
    if (edited.tree.leafCount() == g.tree.leafCount()) {
      QToolTip::showText(view_->viewport()->mapToGlobal(view_->mapFromScene(pos)),
                         tr("A window keeps at least 2 panes (p_w >= 2)"), view_->viewport());
      return;
    }
    pushTreeEdit(edited, tr("Remove split %1").arg(hit.path));
    return;
  }
  if (button == Qt::RightButton) {
    if (hit.window >= 0 && g.isFixed(hit.path.toStdString()))
      doc_->undoStack()->push(new ChangeGrammarCommand(doc_, withSplitUnlocked(g, hit.path.toStdString()),
                                                       tr("Unlock split %1").arg(hit.path)));
    return;
  }
  if (hit.window >= 0) {
    window_ = hit.window;
    path_ = hit.path;
    const grammar::ParseNode* n = grammar::findNode(g.tree, path_.toStdString());
    startRatio_ = n ? n->ratio : 0.0;
    startThickness_ = n ? n->thickness : 0.0;
    pressRatio_ = ratioAt(pos);
    thickness_ = (mods & Qt::ShiftModifier) != 0;
    moved_ = false;
    ++serial_;
    return;
  }
  const SplitHit leaf = leafAt(g, pos);
  if (leaf.window >= 0 && (mods & Qt::ControlModifier)) {
    // Split the pane through the clicked point: a vertical line (hsplit) or, with Shift, a
    // horizontal one (vsplit), in the pane's own coordinates.
    std::vector<grammar::SplitGeometry> splits;
    std::vector<grammar::LeafGeometry> leaves;
    grammar::treeGeometry(g.tree, splits, leaves);
    const std::string lp = leaf.path.toStdString();
    const auto it = std::find_if(leaves.begin(), leaves.end(), [&](const grammar::LeafGeometry& l) { return l.path == lp; });
    if (it == leaves.end()) return;
    bool invertible = false;
    const QPointF u =
        windowTransform(g.quads[static_cast<std::size_t>(leaf.window)]).inverted(&invertible).map(pos);
    if (!invertible) return;
    const bool horizontalLine = (mods & Qt::ShiftModifier) != 0;
    const cv::Rect2d& r = it->rect;
    const double ratio = horizontalLine ? (u.y() - r.y) / std::max(1e-9, r.height) : (u.x() - r.x) / std::max(1e-9, r.width);
    pushTreeEdit(withSplitAdded(g, lp, horizontalLine ? grammar::SplitOp::VSplit : grammar::SplitOp::HSplit, ratio),
                 horizontalLine ? tr("Split %1 top/bottom").arg(leaf.path) : tr("Split %1 left/right").arg(leaf.path));
    return;
  }
  if (leaf.window >= 0)
    doc_->undoStack()->push(new ChangeGrammarCommand(doc_, withLeafLockToggled(g, leaf.path.toStdString()),
                                                     g.isNoSplitLeaf(leaf.path.toStdString())
                                                         ? tr("Allow splitting %1").arg(leaf.path)
                                                         : tr("Mark %1 no split").arg(leaf.path)));
}

void SplitTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  const grammar::EditableParse& g = doc_->grammar();
  if (window_ >= 0 && (buttons & Qt::LeftButton)) {
    moved_ = true;
    if (thickness_) {
      // The bar edge follows the cursor: thickness grows with the distance from the axis.
      const double th = startThickness_ + (std::abs(ratioAt(pos) - startRatio_) - std::abs(pressRatio_ - startRatio_));
      doc_->undoStack()->push(new ChangeGrammarCommand(doc_, withSplitThickness(g, path_.toStdString(), th),
                                                       tr("Change split %1 thickness").arg(path_),
                                                       QStringLiteral("split-%1").arg(serial_)));
      return;
    }
    const double ratio = startRatio_ + (ratioAt(pos) - pressRatio_);
    doc_->undoStack()->push(new ChangeGrammarCommand(doc_, withSplitMoved(g, path_.toStdString(), ratio),
                                                     tr("Move split %1").arg(path_),
                                                     QStringLiteral("split-%1").arg(serial_)));
    return;
  }
  const SplitHit hit = splitAt(g, pos, pickRadius());
  overlay_->setHoverSplit(hit.path);
  overlay_->setHoverLeaf(hit.window < 0 ? leafAt(g, pos).path : QString());
  if (hit.window >= 0) {
    const std::string p = hit.path.toStdString();
    const grammar::ParseNode* n = grammar::findNode(g.tree, p);
    const grammar::RuleSpread* s = g.spread(p);
    QString tip = tr("%1: %2 ratio %3, thickness %4")
                      .arg(hit.path, n && n->op == grammar::SplitOp::HSplit ? QStringLiteral("hsplit") : QStringLiteral("vsplit"))
                      .arg(n ? n->ratio : 0.0, 0, 'f', 3)
                      .arg(n ? n->thickness : 0.0, 0, 'f', 3);
    if (s) tip += tr("\nspread ± %1 (support %2 %)").arg(s->ratio_sd, 0, 'f', 3).arg(qRound(100 * s->support));
    if (g.isFixed(p)) tip += tr("\nlocked (right-click to unlock)");
    view_->viewport()->setToolTip(tip);
  } else {
    view_->viewport()->setToolTip({});
  }
}

void SplitTool::mouseReleased(const QPointF& pos, Qt::MouseButton button) {
  (void)pos;
  (void)button;
  window_ = -1;
  path_.clear();
}

}  // namespace fl::ui
