// The Facade workspace's ch. 6 actions and the lattice extras (Complete Lattice §6.1, Segment
// Wall §6.3, Scrub §6.4, Find Bricks §5.2, rectification §5.3.1, the clean-texture export): each
// runs its job body (facade_jobs.h) through the host's JobRunner and lands as one undo step.
#include <chrono>
#include <optional>

#include <QFileInfo>
#include <QPointer>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/geometry/homography.h"
#include "engine/io/image_io.h"
#include "engine/lattice/bricks.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/scrub.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"
#include "ui/file_dialogs.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/facade_panel.h"
#include "ui/workspaces/facade_jobs.h"
#include "ui/workspaces/facade_workspace.h"

namespace fl::ui {


namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

jobs::Quads windowQuads(const FacadeDocument& doc, bool withAccepted) {
  jobs::Quads q;
  for (const auto& w : doc.lattice().windows) q.push_back(w.quad);
  if (withAccepted)
    for (const auto& w : doc.semantics().inferred)
      if (w.accepted) q.push_back(w.quad);
  return q;
}

cv::Size sizeOf(const QImage& image) { return {image.width(), image.height()}; }

}  // namespace

bool FacadeWorkspace::completeLattice() {
  const QString what = tr("Complete Lattice");
  if (!ready(what)) return false;
  const jobs::Quads quads = windowQuads(*doc_, false);
  if (quads.size() < 2) {
    report(what, tr("The selected lattice has %1 window(s); completion needs at least 2 (Facade ▸ Find Windows).")
                     .arg(quads.size()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();
  const FacadeSemantics cur = doc_->semantics();
  const bool haveWall = jobs::wallFits(cur, sizeOf(pixels));
  struct Out {
    semantics::CompletionResult completion;
    std::vector<std::array<cv::Point2d, 4>> inferred;  // image coordinates
    std::optional<jobs::WallOut> wall;  // segmented in the job when there was none
  };
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<Out>(
      what, doc_,
      [pixels, quads, cur, haveWall](const fl::JobContext& ctx) {
        Out out;
        // §6.1 uses the extent (§6.3) to place no window outside the facade: with no wall yet,
        // the job segments it first; with a rectification, the grid is completed there.
        fl::pipeline::FacadeJobOptions o;  // §6.1 adaptive (per floor), as the CLI's default
        o.segment = !haveWall;
        o.scrub = false;
        const cv::Rect extentFrame = !haveWall ? cv::Rect() : cur.rectification ? cur.extent_rectified : cur.extent;
        // The wall net's map of Segment Wall checks the inferred windows (not predicted again).
        const cv::Mat prior = haveWall ? jobs::wallPriorFits(cur, cv::Size(pixels.width(), pixels.height())) : cv::Mat();
        const auto r = jobs::runStages(FacadeDocument::toMat(pixels), quads, cur.rectification, o, ctx, haveWall ? cur.wall_mask : cv::Mat(),
                                 extentFrame, prior);
        if (!haveWall) out.wall = jobs::wallOut(r);
        out.completion = r.completion;
        for (std::size_t k = 0; k < r.completion.windows.size(); ++k)
          if (r.completion.windows[k].inferred) out.inferred.push_back(r.all_windows[k]);
        ctx.setProgress(1.0, "done");
        return out;
      },
      [this, doc, what](Out&& out) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        if (out.wall) jobs::applyWall(s, *out.wall);
        s.inferred.clear();
        std::size_t k = 0;
        for (const auto& w : out.completion.windows)
          if (w.inferred) s.inferred.push_back({out.inferred[k++], w.row, w.col, false});
        s.completion_mode = semantics::toString(semantics::CompletionMode::Adaptive);
        s.completion_rejected_extent = out.completion.rejected_extent;
        s.completion_rejected_wall = out.completion.rejected_wall;
        const int n = static_cast<int>(s.inferred.size());
        const bool rectified = s.rectification.has_value();
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        if (host())
          host()->logInfo(tr("Complete Lattice%6: %1 inferred windows (%2 x %3 grid; %4 outside the extent, %5 plain "
                             "wall not inferred)")
                              .arg(n)
                              .arg(out.completion.grid.rows)
                              .arg(out.completion.grid.cols)
                              .arg(out.completion.rejected_extent)
                              .arg(out.completion.rejected_wall)
                              .arg(rectified ? tr(" (on the rectified image)") : QString()));
      });
}

bool FacadeWorkspace::segmentWall() {
  const QString what = tr("Segment Wall");
  if (!ready(what)) return false;
  const jobs::Quads quads = windowQuads(*doc_, true);
  if (quads.size() < 2) {
    report(what, tr("The wall model is trained around the windows: the lattice has %1 (at least 2 needed).")
                     .arg(quads.size()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();
  const std::optional<fl::geometry::Rectification> rect = doc_->semantics().rectification;
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<jobs::WallOut>(
      what, doc_,
      [pixels, quads, rect](const fl::JobContext& ctx) {
        // §6.3 reads the extent from row/column sums "because of working with rectified images":
        // with a rectification the wall is segmented there and the mask mapped back.
        fl::pipeline::FacadeJobOptions o;
        o.complete = o.scrub = false;
        return jobs::wallOut(jobs::runStages(FacadeDocument::toMat(pixels), quads, rect, o, ctx));
      },
      [this, doc, what](jobs::WallOut&& w) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        jobs::applyWall(s, w);
        const bool rectified = !w.extent_rectified.empty();
        const double share = 100.0 * s.wallPixels() / std::max(1, w.mask.cols * w.mask.rows);
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        doc->setShowWall(true);
        if (host())
          host()->logInfo(tr("Segment Wall%7: %1 % wall, %2 GMM components, extent %3,%4 %5x%6")
                              .arg(share, 0, 'f', 1)
                              .arg(w.components)
                              .arg(w.extent.x)
                              .arg(w.extent.y)
                              .arg(w.extent.width)
                              .arg(w.extent.height)
                              .arg(rectified ? tr(" (on the rectified image)") : QString()));
      });
}

bool FacadeWorkspace::scrub() {
  const QString what = tr("Scrub");
  if (!ready(what)) return false;
  const FacadeSemantics cur = doc_->semantics();
  semantics::ScrubOptions o;
  try {
    o.method = semantics::scrubMethodFromString(cur.scrub_method);
    o.bases = cur.scrub_bases;
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  std::vector<std::array<cv::Point2d, 4>> quads;
  for (const auto& w : doc_->lattice().windows) quads.push_back(w.quad);
  for (const auto& w : cur.inferred)
    if (w.accepted) quads.push_back(w.quad);
  if (quads.size() < 2) {
    report(what, tr("Scrubbing tiles the facade by its lattice: %1 window(s), at least 2 needed.").arg(quads.size()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();
  const std::optional<fl::geometry::Rectification> rect = cur.rectification;
  struct Out {
    semantics::ScrubResult r;
    double ms = 0;
  };
  QPointer<FacadeDocument> doc(doc_);
  const auto started = std::chrono::steady_clock::now();
  return host()->jobRunner()->start<Out>(
      what, doc_,
      [pixels, quads, o, rect](const fl::JobContext& ctx) {
        // §6.4 works on the rectified facade: the texture exported is the rectified one.
        fl::pipeline::FacadeJobOptions jo;
        jo.segment = jo.complete = false;
        jo.scrub_options = o;
        jo.seed = o.seed;
        const auto t0 = std::chrono::steady_clock::now();
        Out out;
        out.r = jobs::runStages(FacadeDocument::toMat(pixels), quads, rect, jo, ctx).scrub;
        out.ms = msSince(t0);
        ctx.publishPreview(out.r.clean, "scrubbed");
        return out;
      },
      [this, doc, what, started](Out&& out) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        s.clean = out.r.clean;
        s.outliers = out.r.outliers;
        s.outlier_fraction = out.r.outlier_fraction;
        s.replaced_tiles = out.r.replaced_tiles;
        s.tiles = static_cast<int>(out.r.grid.rects.size());
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        doc->setShowClean(true, doc->swipe());
        if (host())
          host()->logInfo(tr("Scrub (%1, %2 bases): %3; scrub %4 ms, job %5 ms")
                              .arg(QString::fromStdString(doc->semantics().scrub_method))
                              .arg(out.r.bases)
                              .arg(scrubSummary(doc->semantics()))
                              .arg(out.ms, 0, 'f', 0)
                              .arg(msSince(started), 0, 'f', 0));
      });
}

bool FacadeWorkspace::exportClean(const QString& file) {
  const QString what = tr("Export clean texture");
  const FacadeSemantics& s = doc_->semantics();
  if (s.clean.empty()) {
    report(what, tr("No scrubbed texture yet: run Facade ▸ Scrub Foreground first."));
    return false;
  }
  const QString ext = QFileInfo(file).suffix().toLower();
  if (ext != QStringLiteral("png") && ext != QStringLiteral("tif") && ext != QStringLiteral("tiff")) {
    report(what, tr("%1: the clean texture is written as PNG or TIFF (.png, .tif)").arg(file));
    return false;
  }
  try {
    // The image first, then its sidecar: both atomic, so neither is ever half written.
    fl::io::writeImage(file.toStdString(), s.clean);
    nlohmann::json j;
    j["image"] = QFileInfo(file).fileName().toStdString();
    j["size"] = {s.clean.cols, s.clean.rows};
    j["lattice"] = doc_->lattice().empty() ? nlohmann::json(nullptr) : doc_->lattice().exportJson();
    j["grammar"] = doc_->grammar().empty() ? nlohmann::json(nullptr) : doc_->grammar().exportJson();
    j["rectification"] = s.rectification ? lattice::rectificationJson(*s.rectification) : nlohmann::json(nullptr);
    j["scrub"] = {{"method", s.scrub_method},     {"bases", s.scrub_bases},       {"tiles", s.tiles},
                  {"replaced_tiles", s.replaced_tiles}, {"outlier_fraction", s.outlier_fraction}};
    nlohmann::json inferred = nlohmann::json::array();
    for (const auto& w : s.inferred) {
      nlohmann::json q = nlohmann::json::array();
      for (const auto& p : w.quad) q.push_back({p.x, p.y});
      inferred.push_back({{"quad", q}, {"row", w.row}, {"col", w.col}, {"accepted", w.accepted}});
    }
    j["inferred_windows"] = inferred;
    if (!s.extent.empty()) j["extent"] = {s.extent.x, s.extent.y, s.extent.width, s.extent.height};
    fl::atomicWriteFile(sidecarPath(file).toStdString(), j.dump(1));
  } catch (const std::exception& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  if (host()) host()->logInfo(tr("exported %1 (+ %2)").arg(file, QFileInfo(sidecarPath(file)).fileName()));
  return true;
}

bool FacadeWorkspace::findBricks() {
  const QString what = tr("Find Bricks");
  if (!ready(what)) return false;
  const QImage pixels = doc_->imagePixels();
  const bool onWall = jobs::wallFits(doc_->semantics(), sizeOf(pixels));
  const jobs::Quads windows = windowQuads(*doc_, true);
  const cv::Mat mask = jobs::brickWallMask(doc_->semantics(), onWall, windows, sizeOf(pixels));
  const QString where = onWall ? tr("on the segmented wall")
                        : mask.empty() ? tr("on the whole image")
                                       : tr("on the image without its %1 windows").arg(windows.size());
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<lattice::BrickResult>(
      what, doc_,
      [pixels, mask](const fl::JobContext& ctx) {
        return lattice::estimateBricks(FacadeDocument::toMat(pixels), mask, {}, ctx);
      },
      [this, doc, what, where](lattice::BrickResult&& b) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        const QString msg = tr("Find Bricks %1: h %2 px, brick width %3 px, %4 rows")
                                .arg(where)
                                .arg(b.h, 0, 'f', 2)
                                .arg(2 * b.w, 0, 'f', 2)
                                .arg(b.rows.size());
        s.bricks = std::move(b);
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        doc->setShowBricks(true);
        if (host()) host()->logInfo(msg);
      });
}

bool FacadeWorkspace::rectifyAuto() {
  const QString what = tr("Rectify");
  if (!ready(what)) return false;
  const QImage pixels = doc_->imagePixels();
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<fl::geometry::Rectification>(
      what, doc_,
      [pixels](const fl::JobContext& ctx) {
        const cv::Mat image = FacadeDocument::toMat(pixels);
        fl::geometry::Rectification r = fl::geometry::estimateRectification(image, {}, ctx);
        ctx.publishPreview(fl::geometry::warpRectified(image, r), "rectified");
        return r;
      },
      [this, doc, what](fl::geometry::Rectification&& r) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        const QString msg = tr("Rectify: %1, %2 segments (%3 / %4 on the vanishing points), rectified %5x%6")
                                .arg(r.metric ? tr("metric, f = %1 px").arg(r.focal_px, 0, 'f', 0) : tr("affine"))
                                .arg(r.segments)
                                .arg(r.inliers_horizontal)
                                .arg(r.inliers_vertical)
                                .arg(r.size.width)
                                .arg(r.size.height);
        s.rectification = std::move(r);
        s.extent_rectified = {};  // of another rectification (the image extent stays)
        s.wall_prior = cv::Mat();  // in the old frame
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        if (host()) host()->logInfo(msg + tr(" — Find Windows now works on the rectified image"));
      });
}

void FacadeWorkspace::clearRectification() {
  if (!doc_->semantics().rectification || doc_->isLocked()) return;
  FacadeSemantics s = doc_->semantics();
  s.rectification.reset();
  s.extent_rectified = {};
  s.wall_prior = cv::Mat();
  doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, std::move(s), tr("Clear rectification")));
}

}  // namespace fl::ui
