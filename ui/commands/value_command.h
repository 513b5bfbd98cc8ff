#pragma once
// An undo step that replaces one value of a document (STYLE.md: one QUndoCommand per edit):
// redo sets the new value, undo the one it had before. With a merge id, successive edits of the
// same document merge into one step (a spin box dragged through many values is one undo). The
// options of the Sequence and Aerial workspaces and their finished jobs' results (a mosaic, a
// clean, a view plan, a corrected track) are such values.
#include <utility>

#include <QString>
#include <QUndoCommand>

namespace fl::ui {

template <class Doc, class T>
class ValueCommand : public QUndoCommand {
 public:
  // How the value is put into the document (the document's setter, or several).
  using Apply = void (*)(Doc*, const T&);

  ValueCommand(Doc* doc, T before, T after, Apply apply, const QString& text, int mergeId = -1)
      : doc_(doc), old_(std::move(before)), new_(std::move(after)), apply_(apply), id_(mergeId) {
    setText(text);
  }
  void redo() override { apply_(doc_, new_); }
  void undo() override { apply_(doc_, old_); }
  int id() const override { return id_; }
  // QUndoStack asks only commands of the same id: the later edit's value wins, the first
  // command's "before" stays.
  bool mergeWith(const QUndoCommand* other) override {
    const auto* o = dynamic_cast<const ValueCommand*>(other);
    if (id_ < 0 || !o || o->doc_ != doc_ || o->apply_ != apply_) return false;
    new_ = o->new_;
    return true;
  }

 private:
  Doc* doc_;
  T old_, new_;
  Apply apply_;
  int id_;
};

}  // namespace fl::ui
