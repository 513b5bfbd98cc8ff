#pragma once
// Editor of fl::pipeline::MosaicJobOptions (copy in, Check(), copy out as an undoable command).
#include <QPointer>
#include <QWidget>

class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QSpinBox;

namespace fl::ui {

class SequenceDocument;

class MosaicOptionsPanel : public QWidget {
  Q_OBJECT

 public:
  explicit MosaicOptionsPanel(SequenceDocument* doc, QWidget* parent = nullptr);
  QSpinBox* maxFeatures() const { return maxFeatures_; }

 private:
  void load();
  void store();
  void updateInfo();

  QPointer<SequenceDocument> doc_;
  QComboBox* features_;
  QSpinBox* maxFeatures_;
  QDoubleSpinBox* ransac_;
  QSpinBox* reference_;
  QLabel* info_;
  QLabel* error_;
  bool loading_ = false;
};

}  // namespace fl::ui
