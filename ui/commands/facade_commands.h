#pragma once
// Undoable edits of a FacadeDocument (Tiled's ChangeValue model, STYLE.md): one generic command
// replaces one of the document's values (the lattice, the grammar, the options) and keeps the
// old one for undo. Commands built with the same non-empty merge key merge into one undo step
// (a corner drag, a split-line drag, a spin box being scrolled).
#include <utility>

#include <QString>
#include <QUndoCommand>

#include "ui/commands/merge_ids.h"
#include "ui/documents/facade_document.h"

namespace fl::ui {

template <class T>
struct FacadeValue;

template <>
struct FacadeValue<lattice::EditableLattice> {
  static constexpr int kId = mergeId(MergeId::FacadeLattice);
  static const lattice::EditableLattice& get(const FacadeDocument* d) { return d->lattice(); }
  static void set(FacadeDocument* d, const lattice::EditableLattice& v) { d->setLattice(v); }
};

template <>
struct FacadeValue<grammar::EditableParse> {
  static constexpr int kId = mergeId(MergeId::FacadeGrammar);
  static const grammar::EditableParse& get(const FacadeDocument* d) { return d->grammar(); }
  static void set(FacadeDocument* d, const grammar::EditableParse& v) { d->setGrammar(v); }
};

template <>
struct FacadeValue<FacadeOptions> {
  static constexpr int kId = mergeId(MergeId::FacadeOptions);
  static const FacadeOptions& get(const FacadeDocument* d) { return d->options(); }
  static void set(FacadeDocument* d, const FacadeOptions& v) { d->setOptions(v); }
};

template <>
struct FacadeValue<FacadeSemantics> {
  static constexpr int kId = mergeId(MergeId::FacadeSemantics);
  static const FacadeSemantics& get(const FacadeDocument* d) { return d->semantics(); }
  static void set(FacadeDocument* d, const FacadeSemantics& v) { d->setSemantics(v); }
};

template <class T>
class ChangeFacadeValueCommand : public QUndoCommand {
 public:
  ChangeFacadeValueCommand(FacadeDocument* doc, T value, const QString& text, QString mergeKey = {},
                           QUndoCommand* parent = nullptr)
      : QUndoCommand(text, parent),
        doc_(doc),
        old_(FacadeValue<T>::get(doc)),
        new_(std::move(value)),
        key_(std::move(mergeKey)) {}

  void redo() override { FacadeValue<T>::set(doc_, new_); }
  void undo() override { FacadeValue<T>::set(doc_, old_); }
  int id() const override { return key_.isEmpty() ? -1 : FacadeValue<T>::kId; }
  bool mergeWith(const QUndoCommand* other) override {
    const auto* o = static_cast<const ChangeFacadeValueCommand*>(other);  // same id: same type
    if (o->doc_ != doc_ || o->key_ != key_) return false;
    new_ = o->new_;
    return true;
  }
  const T& newValue() const { return new_; }

 private:
  FacadeDocument* doc_;
  T old_;
  T new_;
  QString key_;
};

using ChangeLatticeCommand = ChangeFacadeValueCommand<lattice::EditableLattice>;
using ChangeGrammarCommand = ChangeFacadeValueCommand<grammar::EditableParse>;
using SetFacadeOptionsCommand = ChangeFacadeValueCommand<FacadeOptions>;
using ChangeSemanticsCommand = ChangeFacadeValueCommand<FacadeSemantics>;

}  // namespace fl::ui
