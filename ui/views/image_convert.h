#pragma once
// cv::Mat -> QImage conversions. Thread-safe (no QPixmap): jobs call them on the worker so the
// GUI thread only uploads finished images.
#include <QColor>
#include <QImage>

#include <opencv2/core/mat.hpp>

namespace fl::ui {

// 8-bit gray/BGR/BGRA -> deep-copied QImage; 16-bit and float are scaled min..max to 8 bit.
QImage toQImage(const cv::Mat& mat);
// A scalar map (any depth) through a perceptual colour map (viridis), min..max.
QImage toHeatImage(const cv::Mat& scalar);
// A binary mask (non-zero = set) as a transparent overlay of `color` (alpha from color).
QImage toMaskOverlay(const cv::Mat& mask, const QColor& color);
// A thumbnail no taller than `height` px.
QImage toThumbnail(const cv::Mat& mat, int height);

}  // namespace fl::ui
