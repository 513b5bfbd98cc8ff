#pragma once
// Histogram of the MAD mosaic (§4.1.2) with the Ω threshold as a draggable line. Dragging
// shows how many pixels the threshold would select; releasing emits thresholdChosen (the
// workspace turns it into an undoable Ω edit).
#include <vector>

#include <QWidget>

#include <opencv2/core/mat.hpp>

namespace fl::ui {

class MadHistogram : public QWidget {
  Q_OBJECT

 public:
  explicit MadHistogram(QWidget* parent = nullptr);
  // `mad` CV_32F (0 where no timeline), `threshold` the mosaic's automatic one (it sets the
  // range). Empty clears.
  void setData(const cv::Mat& mad, double threshold);
  // Moves the line (an edited Ω's threshold) without changing the range (unless it is outside).
  void setThreshold(double threshold);
  bool hasData() const { return !bins_.empty(); }
  double threshold() const { return threshold_; }
  double maxValue() const { return max_; }
  // Widget x of a MAD value and back (tests, painting).
  int xOf(double value) const;
  double valueAt(int x) const;
  // Pixels with MAD > t.
  int countAbove(double t) const;
  QSize sizeHint() const override { return {240, 90}; }

 Q_SIGNALS:
  void thresholdChosen(double threshold);

 protected:
  void paintEvent(QPaintEvent* event) override;
  void mousePressEvent(QMouseEvent* event) override;
  void mouseMoveEvent(QMouseEvent* event) override;
  void mouseReleaseEvent(QMouseEvent* event) override;

 private:
  std::vector<int> bins_;
  std::vector<float> sorted_;  // MAD values > 0, ascending (counts under a threshold)
  double max_ = 1.0;
  double autoThreshold_ = 0.0;  // setData's threshold
  double threshold_ = 0.0;
  bool dragging_ = false;
};

}  // namespace fl::ui
