#include "ui/views/image_convert.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace fl::ui {
namespace {

cv::Mat to8bit(const cv::Mat& mat) {
  if (mat.depth() == CV_8U) return mat;
  cv::Mat out;
  double lo = 0.0, hi = 0.0;
  cv::minMaxLoc(mat.reshape(1), &lo, &hi);
  const double scale = hi > lo ? 255.0 / (hi - lo) : 0.0;
  mat.convertTo(out, CV_8U, scale, -lo * scale);
  return out;
}

}  // namespace

QImage toQImage(const cv::Mat& mat) {
  if (mat.empty()) return {};
  // 8-bit input is wrapped and converted by Qt only: no OpenCV call, so no parallel_for. (A GUI
  // thread inside an OpenCV/TBB parallel loop can be made to run tasks of a job's parallel loop
  // — the GUI would stall for as long as those take.) RGB32 is what raster pixmaps use, so
  // QPixmap::fromImage() on the GUI thread does not convert again.
  const cv::Mat m8 = to8bit(mat);
  const auto step = static_cast<qsizetype>(m8.step);
  switch (m8.channels()) {
    case 1:
      return QImage(m8.data, m8.cols, m8.rows, step, QImage::Format_Grayscale8)
          .convertToFormat(QImage::Format_RGB32);
    case 3:
      return QImage(m8.data, m8.cols, m8.rows, step, QImage::Format_BGR888)
          .convertToFormat(QImage::Format_RGB32);
    case 4:  // BGRA bytes: RGBA with red and blue swapped
      return QImage(m8.data, m8.cols, m8.rows, step, QImage::Format_RGBA8888)
          .rgbSwapped()
          .convertToFormat(QImage::Format_ARGB32_Premultiplied);
    default:
      return {};
  }
}

QImage toHeatImage(const cv::Mat& scalar) {
  if (scalar.empty()) return {};
  cv::Mat gray = scalar.channels() == 1 ? scalar : cv::Mat();
  if (gray.empty()) cv::cvtColor(to8bit(scalar), gray, cv::COLOR_BGR2GRAY);
  cv::Mat g8;
  double lo = 0.0, hi = 0.0;
  cv::minMaxLoc(gray, &lo, &hi);
  const double scale = hi > lo ? 255.0 / (hi - lo) : 0.0;
  gray.convertTo(g8, CV_8U, scale, -lo * scale);
  cv::Mat colored;
  cv::applyColorMap(g8, colored, cv::COLORMAP_VIRIDIS);
  return toQImage(colored);
}

QImage toMaskOverlay(const cv::Mat& mask, const QColor& color) {
  if (mask.empty()) return {};
  cv::Mat m = mask.channels() == 1 ? mask : cv::Mat();
  if (m.empty()) cv::cvtColor(to8bit(mask), m, cv::COLOR_BGR2GRAY);
  QImage out(m.cols, m.rows, QImage::Format_ARGB32_Premultiplied);
  const QRgb on = qPremultiply(color.rgba());
  for (int y = 0; y < m.rows; ++y) {
    auto* dst = reinterpret_cast<QRgb*>(out.scanLine(y));
    for (int x = 0; x < m.cols; ++x) {
      bool set = false;
      switch (m.depth()) {
        case CV_8U: set = m.at<uchar>(y, x) != 0; break;
        case CV_16U: set = m.at<ushort>(y, x) != 0; break;
        case CV_32F: set = m.at<float>(y, x) != 0.0f; break;
        default: set = false;
      }
      dst[x] = set ? on : 0u;
    }
  }
  return out;
}

QImage toThumbnail(const cv::Mat& mat, int height) {
  if (mat.empty() || height <= 0) return {};
  if (mat.rows <= height) return toQImage(mat);
  cv::Mat small;
  const double s = static_cast<double>(height) / mat.rows;
  cv::resize(mat, small, cv::Size(std::max(1, static_cast<int>(mat.cols * s + 0.5)), height), 0,
             0, cv::INTER_AREA);
  return toQImage(small);
}

}  // namespace fl::ui
