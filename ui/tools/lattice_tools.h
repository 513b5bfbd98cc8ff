#pragma once
// Lattice editing tools (§5.3, editor): drag quad corners (edited quads), add an edge between
// two nodes (pinned, direction inferred), remove an edge (forbidden), add a node by drawing a
// rectangle, delete a node. Every edit is one command on the document's stack; a corner drag
// is one undo step however many moves it has.
#include <optional>

#include <QRectF>

#include "engine/lattice/mcmc.h"
#include "ui/tools/tool.h"

namespace fl::lattice {
struct EditableLattice;
}

namespace fl::ui {


// Hit tests in image coordinates. Nodes drawn by the overlay (linked, added, edited, selected,
// or every token while tokens are shown) are preferred; among them the smallest quad containing
// `pos`, else the nearest centre within `radius`. -1 if none.
bool isDisplayedNode(const lattice::EditableLattice& l, int node, bool showTokens, int selected);
int nodeAt(const lattice::EditableLattice& l, const QPointF& pos, double radius, bool showTokens, int selected);
// Nearest corner of a displayed node within `radius`; node -1 if none.
int cornerAt(const lattice::EditableLattice& l, const QPointF& pos, double radius, bool showTokens, int selected,
             int* corner);
// Nearest current edge (centre-to-centre segment) within `radius`.
std::optional<fl::lattice::EdgeRef> edgeAt(const lattice::EditableLattice& l, const QPointF& pos, double radius);

class CornerTool : public FacadeTool {
  Q_OBJECT

 public:
  CornerTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
  void mouseReleased(const QPointF& pos, Qt::MouseButton button) override;
  bool keyPressed(QKeyEvent* event) override;

 private:
  int node_ = -1, corner_ = -1;
  QPointF pressPos_, startCorner_;
  int serial_ = 0;
  bool moved_ = false;
};

class AddEdgeTool : public FacadeTool {
  Q_OBJECT

 public:
  AddEdgeTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void deactivate() override;
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
  bool keyPressed(QKeyEvent* event) override;

 private:
  int source_ = -1;
};

class RemoveEdgeTool : public FacadeTool {
  Q_OBJECT

 public:
  RemoveEdgeTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
};

class AddNodeTool : public RectangleTool {
  Q_OBJECT

 public:
  AddNodeTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;

 protected:
  void rectangleDrawn(const QRectF& r) override;
};

// "Find Windows Like This" (§5.4): drag a box around one window; the workspace finds every
// window like it (NCC tokens of the box and their lattice) and adds them to the lattice as one
// undo step. The tool only draws the box and hands it on (windowDrawn).
class LikeThisTool : public RectangleTool {
  Q_OBJECT

 public:
  LikeThisTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;

 Q_SIGNALS:
  void windowDrawn(const QRectF& box);

 protected:
  void rectangleDrawn(const QRectF& r) override;
};

class DeleteNodeTool : public FacadeTool {
  Q_OBJECT

 public:
  DeleteNodeTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
};

}  // namespace fl::ui
