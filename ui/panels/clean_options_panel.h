#pragma once
// Editor of fl::pipeline::CleanJobOptions (thesis §4.2–4.3): copy in, Check(), copy out as an
// undoable command. The mosaic part of the options is the Mosaic panel's; the mask edit is
// the brush's.
#include <QPointer>
#include <QWidget>

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QSpinBox;

namespace fl::ui {

class SequenceDocument;

class CleanOptionsPanel : public QWidget {
  Q_OBJECT

 public:
  explicit CleanOptionsPanel(SequenceDocument* doc, QWidget* parent = nullptr);
  QComboBox* appearance() const { return appearance_; }
  QSpinBox* patch() const { return patch_; }
  QSpinBox* stage2Patch() const { return stage2Patch_; }
  QDoubleSpinBox* tauMotion() const { return tauMotion_; }
  QDoubleSpinBox* tMotion() const { return tMotion_; }
  QSpinBox* seed() const { return seed_; }
  QLabel* errorLabel() const { return error_; }

 private:
  void load();
  void store();

  QPointer<SequenceDocument> doc_;
  QComboBox* appearance_;
  QSpinBox* patch_;
  QSpinBox* stage2Patch_;
  QDoubleSpinBox* tauMotion_;
  QDoubleSpinBox* tMotion_;
  QSpinBox* pca_;
  QSpinBox* knnK_;
  QDoubleSpinBox* knnThreshold_;
  QDoubleSpinBox* svmGamma_;
  QComboBox* search_;
  QCheckBox* blend_;
  QSpinBox* seed_;
  QLabel* error_;
  bool loading_ = false;
};

}  // namespace fl::ui
