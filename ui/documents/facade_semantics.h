#pragma once
// The Facade workspace's semantics (thesis ch. 6 beyond the split grammar) and
// the lattice extras (ch. 5) that are not edges: the inferred windows of lattice completion
// (§6.1) with the user's accept/reject decisions, the wall mask and facade extent (§6.3) with
// the user's brush corrections, the scrubbed facade texture (§6.4), the brick grid (§5.2) and the
// rectification the lattice is discovered under (§5.3.1). One plain value replaced by undoable
// commands (ui/commands/facade_commands.h); saved in the project under
// corrections.facade.semantics (the wall mask and the scrubbed texture with its outlier mask as
// PNGs in base64: inside the project file, so they are written by its one atomic save and come
// back on open exactly as they were).
#include <array>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/geometry/rectify.h"
#include "engine/lattice/bricks.h"
#include "engine/lattice/lattice.h"

namespace fl::ui {

// A window inferred by completion (§6.1): not seen, placed by the regular/per-floor grid.
// Rejecting one removes it; accepting keeps it (accepted ones are exported as windows).
struct InferredWindow {
  std::array<cv::Point2d, 4> quad;  // TL, BL, BR, TR
  int row = 0, col = 0;             // cell of the completed grid
  bool accepted = false;            // false: pending (drawn dashed), true: accepted by the user
  bool operator==(const InferredWindow&) const = default;
};

struct FacadeSemantics {
  // §6.1 completion of the selected lattice.
  std::vector<InferredWindow> inferred;
  std::string completion_mode;  // "adaptive" | "regular"; empty: not run
  int completion_rejected_extent = 0, completion_rejected_wall = 0;
  // §6.3 wall segmentation: CV_8U, 255 = wall, the image's size; empty: not run.
  cv::Mat wall_mask;
  cv::Rect extent;           // facade extent (from the automatic mask's row/column sums), image pixels
  cv::Rect extent_rectified; // the same in the rectified image when the wall was segmented there
                             // (empty otherwise); `extent` is then its bounding box in the image
  int wall_components = 0;   // GMM components chosen by BIC
  int wall_edits = 0;        // brush strokes applied since the segmentation
  // The learned wall likelihood the segmentation used (CV_32F, in the frame it ran in: the
  // rectified image when extent_rectified is set, else the image; empty: none). Complete
  // Lattice checks inferred windows against it instead of running the wall net again. Not
  // saved: after opening a project the job predicts it again from the photo.
  cv::Mat wall_prior;
  // §6.4 scrub: the last result and its settings (all saved).
  std::string scrub_method = "ppca";
  int scrub_bases = 8;
  cv::Mat clean;             // CV_8UC3 scrubbed texture, the image's size (or the rectified one)
  cv::Mat outliers;          // CV_8U 255 = MAD outlier
  double outlier_fraction = 0;
  int replaced_tiles = 0, tiles = 0;
  // §5.2 brick spectra.
  std::optional<fl::lattice::BrickResult> bricks;
  // §5.3.1 rectification (auto from vanishing points or from 4 clicked corners); set: Find
  // Windows discovers the lattice on the rectified image (coordinates stay image coordinates).
  std::optional<fl::geometry::Rectification> rectification;
  std::array<cv::Point2d, 4> rectify_corners{};  // the manual 4 points (method "manual")

  bool hasWall() const { return !wall_mask.empty(); }
  int wallPixels() const;
  // Inferred window under `pos` (image coordinates), -1 if none.
  int inferredAt(const cv::Point2d& pos) const;

  nlohmann::json toJson() const;
  // Throws fl::InputError naming `where`; `imageSize` (if known) checks the mask's size.
  static FacadeSemantics fromJson(const nlohmann::json& j, const std::string& where, cv::Size imageSize = {});
};

// Pure edits (each returns the edited copy; masks are cloned, never shared with the old value).
FacadeSemantics withInferredAccepted(FacadeSemantics s, int index, bool accepted);
FacadeSemantics withInferredRejected(FacadeSemantics s, int index);
// A brush dab (a line from `from` to `to`, radius px) painting wall (255) or erasing it (0).
FacadeSemantics withWallStroke(FacadeSemantics s, const cv::Point2d& from, const cv::Point2d& to, int radius,
                               bool erase);

}  // namespace fl::ui
