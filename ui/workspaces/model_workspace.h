#pragma once
// The Model workspace (thesis §1.1): the buildings extruded from the project's
// footprints in a 3D view, clean facade texture maps on their facades (from files or the
// Sequence workspace's clean/median result), median-vs-clean toggle, the planned cameras as
// frustums, and the 4-point texture placement tool on the 2D texture beside the 3D view.

#include <optional>

#include "ui/workspaces/model_texture_files.h"
#include "ui/workspaces/workspace.h"

class QCheckBox;
class QFileSystemWatcher;
class QProgressBar;
class QPushButton;
class QTimer;
class QComboBox;
class QLabel;
class QSpinBox;
class QVBoxLayout;

namespace fl::ui {

class ModelDocument;
struct FacadeTextureSource;
class JobRunner;
class ModelView;
class ProjectSession;
class TextureCornerTool;

class ModelWorkspace : public Workspace {
  Q_OBJECT

 public:
  ModelWorkspace(ProjectSession* session, QWidget* parent = nullptr);
  ~ModelWorkspace() override;

  ModelDocument* modelDocument() const { return doc_; }
  // The 3D view, created when the workspace is first shown (it needs an OpenGL context, which
  // the offscreen platform cannot give); null before that or without OpenGL.
  ModelView* modelView() const { return view3d_; }
  TextureCornerTool* cornerTool() const { return tool_; }

  // Extrudes every footprint of `geojson` (its height property, else `defaultHeight`).
  // Returns false (and reports) on a bad file.
  bool loadFootprints(const QString& geojson, double defaultHeight = 10.0);
  // Guards of a plan.geojson (facadelab-cli plan) as camera frustums.
  bool loadPlan(const QString& planGeojson);
  // Undoable: the current facade gets `clean` (and `median`) from files / the sequence.
  bool assignTextureFiles(const QString& clean, const QString& median = {});
  // What Assign Texture… does: a file not decoded yet is decoded in the texture job (progress,
  // Cancel) and the assignment (one undo step) lands on the facade that was current when it
  // was chosen; a decoded file is assigned at once. False if nothing was started.
  bool assignTextureFileInBackground(const QString& clean);
  bool assignSequenceTexture();
  // Applies the project's texture assignments that wait for the buildings / files / sequence
  // (ModelDocument::pendingTextures). Entries that cannot be applied stay pending; each problem
  // is one line of the returned list (also logged). Texture files not decoded yet are decoded
  // off the GUI thread (textureLoader(), progress + Cancel in the options panel); their
  // entries stay pending meanwhile (the view shows those facades untextured) and are applied
  // when the decode lands. A cancelled load leaves them pending (saved back unchanged).
  QStringList restoreTextures();
  // The texture decoder (its own JobRunner: it runs beside the window's input loads).
  JobRunner* textureLoader() const { return loader_; }
  bool texturesLoading() const;
  // Spins the event loop until no texture decode runs or is queued (tests, --screenshot).
  bool waitForTextures(int timeoutMs);
  // Texture files that changed on disk (a re-cleaned map) are decoded again and every facade
  // that uses them follows (also run by the file watcher, after a short settle delay).
  void reloadChangedTextureFiles();
  const TextureFileCache& textureFiles() const { return files_; }
  // What the last restoreTextures() could not apply (for the tests and the panel).
  const QStringList& restoreProblems() const { return restoreProblems_; }
  void addMenus(QMenuBar* bar) override;

 protected:
  void showEvent(QShowEvent* e) override;

 private:
  void ensureView();
  void rebuildAll();
  void applyTexture(int building, int facade);
  void selectPicked(int building, int facade);
  void syncControls();
  void report(const QString& title, const QString& message);
  bool assignTextureFilesTo(int building, int facade, const QString& clean, const QString& median = {});
  void startDecode(const std::vector<FileStamp>& files);
  void onDecoded(DecodedTextures&& decoded);
  // Facades whose file's cached image is newer than what they show get it (not an edit); all
  // facades, or only (building, facade).
  void refreshFromCache(int building = -1, int facade = -1);
  // The Sequence's current result as a texture source (clean map + median; `old`'s corners kept
  // when the size matches); nullopt without a mosaic.
  std::optional<FacadeTextureSource> sequenceTexture(const FacadeTextureSource* old) const;
  // Every "sequence" texture follows the Sequence's latest result (not undoable: a live link).
  // `assignCurrent`: an untextured current facade gets it too (a new result, new footprints).
  void followSequence(bool resultChanged, bool assignCurrent);
  void syncWatchedFiles();

  ProjectSession* session_;
  ModelDocument* doc_;
  QVBoxLayout* viewBox_ = nullptr;
  QLabel* placeholder_ = nullptr;
  ModelView* view3d_ = nullptr;  // child of the 3D box
  TextureCornerTool* tool_ = nullptr;
  QComboBox* building_ = nullptr;
  QSpinBox* facade_ = nullptr;
  QCheckBox* median_ = nullptr;
  QLabel* stats_ = nullptr;
  QStringList restoreProblems_;
  TextureFileCache files_;
  JobRunner* loader_ = nullptr;
  bool decodeAgain_ = false;  // files were asked for while a decode ran
  QWidget* loadRow_ = nullptr;
  QProgressBar* loadProgress_ = nullptr;
  QPushButton* loadCancel_ = nullptr;
  QFileSystemWatcher* watcher_ = nullptr;
  QTimer* changedTimer_ = nullptr;
};

}  // namespace fl::ui
