#pragma once
// The split tool (§6.2): drag a split line of the window grammar to fix its offset
// (every window follows: the tree is shared; the split and the splits it lies in become fixed
// productions for re-parsing), click a leaf to mark it "no split" (or clear the mark), right-
// click a split line to unlock it. Hovering a line shows its posterior spread in the tooltip.
#include <QString>

#include "ui/tools/tool.h"

namespace fl::grammar {
struct EditableParse;
}

namespace fl::ui {


struct SplitHit {
  int window = -1;
  QString path;  // split path (line hit) or leaf path
  double distancePx = 0.0;
};
// Split line within `radius` (image units) of `pos` on any parsed window; window -1 if none.
SplitHit splitAt(const grammar::EditableParse& g, const QPointF& pos, double radius);
// Leaf region containing `pos`; window -1 if none.
SplitHit leafAt(const grammar::EditableParse& g, const QPointF& pos);

class SplitTool : public FacadeTool {
  Q_OBJECT

 public:
  SplitTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
  void mouseReleased(const QPointF& pos, Qt::MouseButton button) override;

 private:
  double ratioAt(const QPointF& pos) const;
  void pushTreeEdit(const grammar::EditableParse& edited, const QString& text);

  int window_ = -1;
  QString path_;
  double pressRatio_ = 0.0, startRatio_ = 0.0, startThickness_ = 0.0;
  bool thickness_ = false;  // Shift+drag: change the bar's thickness
  int serial_ = 0;
  bool moved_ = false;
};

}  // namespace fl::ui
