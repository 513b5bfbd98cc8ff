// Offline helper for scripts/train_windows.py (not part of the build): Debian's python3-torch
// comes without an image decoder, so this reads each image with OpenCV, scales it so its long
// side is `long_side` px (INTER_AREA, the same resize the engine's window evidence uses) and
// writes the BGR bytes as "<rows> <cols>\n" + rows*cols*3 bytes. --nearest: label maps (class
// colours or ids must not be blended), INTER_NEAREST.
// Usage: windows_prep [--nearest] LONG_SIDE OUT_DIR IMAGE...
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>

int main(int argc, char** argv) {
  const bool nearest = argc > 1 && std::string(argv[1]) == "--nearest";
  if (nearest) --argc, ++argv;
  if (argc < 4) {
    std::fprintf(stderr, "usage: windows_prep [--nearest] LONG_SIDE OUT_DIR IMAGE...\n");
    return 2;
  }
  const int long_side = std::stoi(argv[1]);
  const std::string out_dir = argv[2];
  for (int i = 3; i < argc; ++i) {
    const std::string path = argv[i];
    const cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
    if (img.empty()) {
      std::fprintf(stderr, "windows_prep: cannot read %s\n", path.c_str());
      return 1;
    }
    const double s = double(long_side) / std::max(img.cols, img.rows);
    cv::Mat small;
    cv::resize(img, small, cv::Size(std::max(1, int(img.cols * s + 0.5)), std::max(1, int(img.rows * s + 0.5))), 0,
               0, nearest ? cv::INTER_NEAREST : s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
    std::string stem = path.substr(path.find_last_of('/') + 1);
    stem = stem.substr(0, stem.find_last_of('.'));
    std::ofstream out(out_dir + "/" + stem + ".raw", std::ios::binary);
    out << small.rows << ' ' << small.cols << ' ' << img.rows << ' ' << img.cols << '\n';
    for (int r = 0; r < small.rows; ++r) out.write(small.ptr<const char>(r), std::streamsize(small.cols) * 3);
  }
  return 0;
}
