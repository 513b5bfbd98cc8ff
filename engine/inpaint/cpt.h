#pragma once
// The fill front of CPT inpainting (Criminisi, Pérez, Toyama; thesis §2.2.2): target pixels
// with a non-target 4-neighbour, ordered by priority P(p) = C(p) D(p) with the confidence
// C(p) = Σ_{q ∈ Ψp \ Ω} C(q) / |Ψp| and the data term D(p) = |∇I⊥ · n_p| (strongest isophote
// of the known part of Ψp against the front normal), plus a small ε so flat areas still fill.
// Priorities are kept in a lazily invalidated max-heap and recomputed only around fills.
#include <cstdint>
#include <queue>
#include <vector>

#include <opencv2/core.hpp>

namespace fl::inpaint {

class CptFront {
 public:
  // target: CV_8U 255 = to fill (modified through markFilled); known: CV_8U 255 where the
  // image holds data (Φ and filled pixels); confidence: CV_32F; image: CV_32FC3.
  CptFront(const cv::Mat& target, const cv::Mat& known, const cv::Mat& confidence,
           const cv::Mat& image, int patch);

  // Highest-priority front pixel not rejected; false when the front is exhausted.
  bool pop(cv::Point& p);
  // p is never offered again (its patch met the stopping criterion).
  void reject(cv::Point p);
  // Marks q filled (no longer target, known, confidence c, colour already written in image).
  void markFilled(cv::Point q, float c);
  // Recomputes priorities of front pixels near `box` after fills inside it.
  void refresh(const cv::Rect& box);
  double confidenceTerm(cv::Point p) const;
  int rejected() const { return rejected_count_; }

  const cv::Mat& target() const { return target_; }
  const cv::Mat& confidence() const { return conf_; }

 private:
  bool isFront(int x, int y) const;
  double priority(int x, int y) const;
  void push(int x, int y);
  struct Entry {
    double priority;
    int index;
    std::uint32_t stamp;
    bool operator<(const Entry& o) const {
      return priority != o.priority ? priority < o.priority : index > o.index;
    }
  };
  cv::Mat target_, known_, conf_, image_, grey_;
  int patch_;
  std::vector<std::uint32_t> stamp_;
  std::vector<unsigned char> rejected_;
  std::priority_queue<Entry> heap_;
  int rejected_count_ = 0;
};

}  // namespace fl::inpaint
