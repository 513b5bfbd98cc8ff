#include "ui/panels/mad_histogram.h"

#include <algorithm>
#include <cmath>

#include <QMouseEvent>
#include <QPainter>

namespace fl::ui {
namespace {
constexpr int kBins = 64;
constexpr int kMargin = 4;
constexpr int kTextH = 16;
}  // namespace

MadHistogram::MadHistogram(QWidget* parent) : QWidget(parent) {
  setMinimumHeight(80);
  setCursor(Qt::SizeHorCursor);
  setToolTip(tr("MAD histogram (§4.1.2): drag the red line to change the Ω threshold"));
}

void MadHistogram::setData(const cv::Mat& mad, double threshold) {
  bins_.clear();
  sorted_.clear();
  threshold_ = threshold;
  if (mad.empty() || mad.type() != CV_32F) {
    update();
    return;
  }
  sorted_.reserve(static_cast<size_t>(mad.total()));
  for (int y = 0; y < mad.rows; ++y) {
    const float* p = mad.ptr<float>(y);
    for (int x = 0; x < mad.cols; ++x)
      if (p[x] > 0.0f) sorted_.push_back(p[x]);
  }
  std::sort(sorted_.begin(), sorted_.end());
  if (sorted_.empty()) {
    update();
    return;
  }
  // The range ends at the 99th percentile, but at most 3x the automatic threshold (and at least
  // 1.5x): MAD beyond that is polluted at any sensible threshold, and the whole tail in a
  // 240 px histogram made a 60 px drag move the threshold from 3.0 to 13.6. Values past the
  // range are counted in the last bin.
  const double p99 = sorted_[static_cast<size_t>(0.99 * (sorted_.size() - 1))];
  autoThreshold_ = threshold;
  max_ = threshold > 0.0 ? std::clamp(p99, threshold * 1.5, threshold * 3.0) : std::max(p99, 1e-6);
  max_ = std::max(max_, 1e-6);
  bins_.assign(kBins, 0);
  for (float v : sorted_) bins_[std::min(kBins - 1, static_cast<int>(v / max_ * kBins))]++;
  update();
}

void MadHistogram::setThreshold(double threshold) {
  if (threshold <= 0.0) threshold = autoThreshold_;
  if (dragging_ || threshold == threshold_) return;
  threshold_ = threshold;
  if (!bins_.empty() && threshold > max_) {  // an edit past the range (e.g. typed elsewhere)
    max_ = threshold * 1.1;
    std::fill(bins_.begin(), bins_.end(), 0);
    for (float v : sorted_) bins_[std::min(kBins - 1, static_cast<int>(v / max_ * kBins))]++;
  }
  update();
}

int MadHistogram::xOf(double v) const {
  const int w = width() - 2 * kMargin;
  return kMargin + static_cast<int>(std::lround(std::clamp(v / max_, 0.0, 1.0) * w));
}

double MadHistogram::valueAt(int x) const {
  const int w = std::max(1, width() - 2 * kMargin);
  return std::clamp(double(x - kMargin) / w, 0.0, 1.0) * max_;
}

int MadHistogram::countAbove(double t) const {
  return static_cast<int>(sorted_.end() - std::upper_bound(sorted_.begin(), sorted_.end(), float(t)));
}

void MadHistogram::paintEvent(QPaintEvent*) {
  QPainter p(this);
  p.fillRect(rect(), palette().color(QPalette::Base));
  if (bins_.empty()) {
    p.setPen(palette().color(QPalette::PlaceholderText));
    p.drawText(rect(), Qt::AlignCenter, tr("MAD histogram after a mosaic"));
    return;
  }
  const int h = height() - kTextH - kMargin;
  const double top = std::log1p(*std::max_element(bins_.begin(), bins_.end()));
  const double bw = double(width() - 2 * kMargin) / kBins;
  p.setPen(Qt::NoPen);
  p.setBrush(palette().color(QPalette::Mid));
  for (int i = 0; i < kBins; ++i) {
    const double bh = top > 0 ? std::log1p(bins_[i]) / top * (h - kMargin) : 0;  // log counts
    p.drawRect(QRectF(kMargin + i * bw, kMargin + h - bh, std::max(1.0, bw - 1), bh));
  }
  const int x = xOf(threshold_);
  p.setPen(QPen(QColor(230, 40, 40), 2));
  p.drawLine(x, kMargin, x, kMargin + h);
  p.setPen(palette().color(QPalette::Text));
  const int above = countAbove(threshold_);
  p.drawText(QRect(kMargin, height() - kTextH, width() - 2 * kMargin, kTextH), Qt::AlignLeft | Qt::AlignVCenter,
             tr("threshold %1 · %2 % above")
                 .arg(threshold_, 0, 'f', 1)
                 .arg(100.0 * above / std::max<size_t>(1, sorted_.size()), 0, 'f', 1));
}

void MadHistogram::mousePressEvent(QMouseEvent* e) {
  if (bins_.empty() || e->button() != Qt::LeftButton || !isEnabled()) return;
  dragging_ = true;
  threshold_ = valueAt(e->position().toPoint().x());
  update();
}

void MadHistogram::mouseMoveEvent(QMouseEvent* e) {
  if (!dragging_) return;
  threshold_ = valueAt(e->position().toPoint().x());
  update();
}

void MadHistogram::mouseReleaseEvent(QMouseEvent* e) {
  if (!dragging_ || e->button() != Qt::LeftButton) return;
  dragging_ = false;
  threshold_ = valueAt(e->position().toPoint().x());
  update();
  Q_EMIT thresholdChosen(threshold_);
}

}  // namespace fl::ui
