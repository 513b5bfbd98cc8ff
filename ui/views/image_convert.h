#pragma once
// cv::Mat -> QImage conversions. Thread-safe (no QPixmap): jobs call them on the worker so the
// GUI thread only uploads finished images.
#include <QColor>
#include <QImage>

#include <opencv2/core/mat.hpp>

namespace fl::ui {

// 8-bit gray/BGR/BGRA -> deep-copied QImage (RGB32/ARGB32_Premultiplied); 16-bit and float
// are scaled min..max to 8 bit first (that part uses OpenCV: call it on a worker). 8-bit input
// makes no OpenCV call, so it is safe on the GUI thread while a job runs.
QImage toQImage(const cv::Mat& mat);
// A scalar map (any depth) through a perceptual colour map (viridis), min..max.
QImage toHeatImage(const cv::Mat& scalar);
// A binary mask (non-zero = set) as a transparent overlay of `color` (alpha from color).
QImage toMaskOverlay(const cv::Mat& mask, const QColor& color);
// A thumbnail no taller than `height` px.
QImage toThumbnail(const cv::Mat& mat, int height);

}  // namespace fl::ui
