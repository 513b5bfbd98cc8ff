#include "ui/workspaces/model_workspace.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <QCheckBox>
#include <QComboBox>
#include <QCoreApplication>
#include <QElapsedTimer>
#include <QEventLoop>
#include <QFileDialog>
#include <QFileInfo>
#include <QFileSystemWatcher>
#include <QHBoxLayout>
#include <QFormLayout>
#include <QLabel>
#include <QMenu>
#include <QMenuBar>
#include <QOffscreenSurface>
#include <QOpenGLContext>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QSplitter>
#include <QTimer>
#include <QVBoxLayout>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/aerial/map.h"
#include "engine/core/error.h"
#include "engine/io/geojson.h"
#include "engine/io/image_io.h"
#include "engine/model/export.h"
#include "ui/commands/model_commands.h"
#include "ui/documents/model_document.h"
#include "ui/documents/project_session.h"
#include "ui/file_dialogs.h"
#include "ui/jobs/job_runner.h"
#include "ui/tools/texture_corner_tool.h"
#include "ui/views/image_view.h"
#include "ui/views/model_view.h"

namespace fl::ui {

namespace {

// Can this platform give us an OpenGL context (offscreen QPA without GLX cannot)?
bool openGlAvailable() {
  static const bool ok = [] {
    QOpenGLContext ctx;
    if (!ctx.create()) return false;
    QOffscreenSurface surface;
    surface.setFormat(ctx.format());
    surface.create();
    return ctx.makeCurrent(&surface);
  }();
  return ok;
}

cv::Mat toBgr(const QImage& image) {
  const QImage rgb = image.convertToFormat(QImage::Format_RGB888);
  cv::Mat bgr;
  cv::cvtColor(cv::Mat(rgb.height(), rgb.width(), CV_8UC3, const_cast<uchar*>(rgb.constBits()),
                       static_cast<std::size_t>(rgb.bytesPerLine())),
               bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

}  // namespace

ModelWorkspace::ModelWorkspace(ProjectSession* session, QWidget* parent)
    : Workspace(QStringLiteral("model"), tr("3D Model"), QIcon(QStringLiteral(":/icons/facade.svg")),
                new ModelDocument, parent),
      session_(session),
      doc_(static_cast<ModelDocument*>(document())) {
  doc_->setParent(this);
  view_->setPlaceholderText(tr("Facade texture\n\nModel ▸ Assign Texture… or run the Sequence "
                               "mosaic, then drag the 4 corners onto the facade."));
  tool_ = new TextureCornerTool(doc_, view_, this);

  auto* split = new QSplitter(Qt::Horizontal, this);
  split->setObjectName(QStringLiteral("modelSplitter"));
  auto* box3d = new QWidget(split);
  viewBox_ = new QVBoxLayout(box3d);
  viewBox_->setContentsMargins(0, 0, 0, 0);
  placeholder_ = new QLabel(tr("3D Model workspace\n\nOpen a project with footprints or "
                               "Model ▸ Open Footprints…"), box3d);
  placeholder_->setAlignment(Qt::AlignCenter);
  viewBox_->addWidget(placeholder_);
  split->addWidget(box3d);
  split->addWidget(view_);
  split->setStretchFactor(0, 3);
  split->setStretchFactor(1, 2);
  split->setSizes({600, 400});
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  layout->addWidget(split);

  // Options dock: which facade the 2D view edits, median vs clean, the view's numbers.
  auto* options = new QWidget(this);
  auto* form = new QFormLayout(options);
  building_ = new QComboBox(options);
  building_->setObjectName(QStringLiteral("modelBuilding"));
  facade_ = new QSpinBox(options);
  facade_->setObjectName(QStringLiteral("modelFacade"));
  median_ = new QCheckBox(tr("Show the median mosaic (before cleaning)"), options);
  median_->setObjectName(QStringLiteral("modelShowMedian"));
  auto* assign = new QPushButton(tr("Assign Texture…"), options);
  auto* fromSeq = new QPushButton(tr("Use Sequence Result"), options);
  auto* reset = new QPushButton(tr("Reset Camera"), options);
  stats_ = new QLabel(options);
  stats_->setObjectName(QStringLiteral("modelStats"));
  stats_->setWordWrap(true);
  form->addRow(tr("Building"), building_);
  form->addRow(tr("Facade"), facade_);
  form->addRow(median_);
  form->addRow(assign);
  form->addRow(fromSeq);
  form->addRow(reset);
  auto* frame = new QPushButton(tr("Frame Building"), options);
  form->addRow(frame);
  // Last, so its wrapped lines (numbers, restore problems) grow the form instead of being
  // clipped under the buttons.
  stats_->setMinimumHeight(stats_->fontMetrics().lineSpacing() * 4);
  // Texture files decoding off the GUI thread (project open, a file changed): progress + Cancel.
  loadRow_ = new QWidget(options);
  auto* loadLayout = new QHBoxLayout(loadRow_);
  loadLayout->setContentsMargins(0, 0, 0, 0);
  loadProgress_ = new QProgressBar(loadRow_);
  loadProgress_->setObjectName(QStringLiteral("modelTextureProgress"));
  loadProgress_->setRange(0, 1000);
  loadProgress_->setTextVisible(true);
  loadCancel_ = new QPushButton(tr("Cancel"), loadRow_);
  loadCancel_->setObjectName(QStringLiteral("modelTextureCancel"));
  loadLayout->addWidget(loadProgress_, 1);
  loadLayout->addWidget(loadCancel_);
  loadRow_->setVisible(false);
  form->addRow(loadRow_);
  form->addRow(stats_);
  setOptionsWidget(options);

  loader_ = new JobRunner(this);
  connect(loadCancel_, &QPushButton::clicked, loader_, &JobRunner::cancel);
  connect(loader_, &JobRunner::busyChanged, loadRow_, &QWidget::setVisible);
  connect(loader_, &JobRunner::progressChanged, this, [this](double f, const QString& stage) {
    if (f >= 0) loadProgress_->setValue(static_cast<int>(f * 1000));
    loadProgress_->setFormat(tr("Textures: %1").arg(stage));
  });
  connect(loader_, &JobRunner::finished, this, [this](JobRunner::Outcome outcome, const QString& message, double s) {
    if (outcome == JobRunner::Outcome::Cancelled) {
      const int waiting = static_cast<int>(doc_->pendingTextures().size());
      const QString m = waiting == 0 ? tr("texture loading cancelled")
                                     : tr("texture loading cancelled: %n saved texture(s) not applied (kept in the "
                                          "project)", nullptr, waiting);
      if (host()) host()->logInfo(tr("3D model: %1").arg(m));
      decodeAgain_ = false;
    } else if (outcome == JobRunner::Outcome::Failed) {
      report(tr("Load Textures"), message);
      decodeAgain_ = false;
    } else if (host()) {
      host()->logInfo(tr("3D model: textures decoded in %1 s").arg(s, 0, 'f', 2));
    }
    syncControls();
    if (decodeAgain_) {  // asked for more while this one ran
      decodeAgain_ = false;
      restoreTextures();
      reloadChangedTextureFiles();
    }
  });
  // A re-cleaned texture file: decode it again once the writer is done (files are often
  // written in several steps, or replaced by a rename).
  watcher_ = new QFileSystemWatcher(this);
  changedTimer_ = new QTimer(this);
  changedTimer_->setSingleShot(true);
  changedTimer_->setInterval(250);
  connect(watcher_, &QFileSystemWatcher::fileChanged, changedTimer_, qOverload<>(&QTimer::start));
  connect(changedTimer_, &QTimer::timeout, this, &ModelWorkspace::reloadChangedTextureFiles);

  connect(building_, &QComboBox::currentIndexChanged, this, [this](int b) {
    if (b < 0) return;
    doc_->setCurrent(b, 0);
    if (view3d_) view3d_->resetView(b);  // chosen from the list: show it
  });
  connect(facade_, &QSpinBox::valueChanged, this, [this](int f) { doc_->setCurrent(doc_->currentBuilding(), f); });
  connect(median_, &QCheckBox::toggled, doc_, &ModelDocument::setShowMedian);
  connect(assign, &QPushButton::clicked, this, [this] {
    const QString f = chooseOpenFile(this, tr("Clean Texture Map"), tr("Images (*.png *.jpg *.jpeg *.tif *.tiff)"));
    if (!f.isEmpty()) assignTextureFileInBackground(f);
  });
  connect(fromSeq, &QPushButton::clicked, this, &ModelWorkspace::assignSequenceTexture);
  connect(reset, &QPushButton::clicked, this, [this] {
    if (view3d_) view3d_->resetView();
  });
  connect(frame, &QPushButton::clicked, this, [this] {
    if (view3d_) view3d_->resetView(doc_->currentBuilding());
  });

  connect(doc_, &ModelDocument::buildingsReset, this, &ModelWorkspace::rebuildAll);
  connect(doc_, &ModelDocument::textureChanged, this, &ModelWorkspace::applyTexture);
  connect(doc_, &ModelDocument::textureChanged, this, &ModelWorkspace::syncWatchedFiles);
  // An undo/redo brings back a source captured before its file was re-cleaned: it shows the
  // file's current pixels (from the cache) instead.
  connect(doc_, &ModelDocument::textureChanged, this, [this](int b, int f) {
    refreshFromCache(b, f);
    followSequence(false, false);
  });
  connect(doc_, &ModelDocument::showMedianChanged, this, [this] {
    for (const auto& [key, src] : doc_->textures()) applyTexture(key.first, key.second);
    syncControls();
  });
  connect(doc_, &ModelDocument::camerasChanged, this, [this] {
    if (view3d_) {
      view3d_->setCameras(doc_->cameras());
      view3d_->resetView();  // frame the cameras too
    }
    syncControls();
  });
  // The current facade is framed in yellow in 3D (picked there or chosen in the panel); the
  // camera stays where the user put it.
  connect(doc_, &ModelDocument::currentChanged, this, [this] {
    syncControls();
    view_->fitToWindow();
    if (view3d_ && !doc_->buildings().empty())
      view3d_->setHighlight(doc_->currentBuilding(), doc_->currentFacade());
  });

  // The project's footprints become the buildings; a new sequence result textures the
  // current facade unless it has a texture from a file.
  // The saved texture assignments follow (restoreTextures, from loadFootprints).
  connect(session_, &ProjectSession::loaded, this, [this] {
    const auto fp = session_->snapshot().footprints;
    if (!fp.empty()) loadFootprints(QString::fromStdString(fp.string()));
  });
  // A facade textured with the Sequence result shows the Sequence's latest result: the clean
  // map once Clean ran (§4.3), the median mosaic before. The link is live and not an edit, so
  // it follows Mosaic and Clean without undo entries the user never asked for; "Use Sequence
  // Result" (a user's choice) is the undoable one.
  auto follow = [this] {
    if (session_->sequence()->mosaic()) restoreTextures();  // saved "sequence" assignments
    followSequence(true, true);
  };
  connect(session_->sequence(), &SequenceDocument::mosaicChanged, this, follow);
  connect(session_->sequence(), &SequenceDocument::cleanChanged, this, follow);
  syncControls();
  // Saved and loaded with the project (texture assignments, median toggle).
  session_->addDocument(doc_);
}

ModelWorkspace::~ModelWorkspace() = default;

void ModelWorkspace::report(const QString& title, const QString& message) {
  if (host())
    host()->reportError(title, message);
  else
    qWarning("%s: %s", qPrintable(title), qPrintable(message));
}

void ModelWorkspace::showEvent(QShowEvent* e) {
  Workspace::showEvent(e);
  ensureView();
}

void ModelWorkspace::ensureView() {
  if (view3d_ || !placeholder_) return;
  if (!openGlAvailable()) {
    placeholder_->setText(tr("The 3D view needs OpenGL, which this display platform does not "
                             "offer (e.g. QT_QPA_PLATFORM=offscreen)."));
    return;
  }
  view3d_ = new ModelView(placeholder_->parentWidget());
  view3d_->setObjectName(QStringLiteral("modelView3d"));
  viewBox_->addWidget(view3d_);
  placeholder_->hide();
  connect(view3d_, &VtkView::frameRendered, this, &ModelWorkspace::syncControls);
  connect(view3d_, &ModelView::facadeClicked, this, &ModelWorkspace::selectPicked);
  rebuildAll();
}

void ModelWorkspace::selectPicked(int building, int facade) {
  if (building < 0 || building >= static_cast<int>(doc_->buildings().size())) return;
  // A roof: the building, keeping the facade number when it has one.
  const int n = static_cast<int>(doc_->buildings()[static_cast<std::size_t>(building)].facades.size());
  if (facade < 0) facade = doc_->currentFacade() < n ? doc_->currentFacade() : 0;
  doc_->setCurrent(building, facade);
  if (host())
    host()->logInfo(tr("3D: picked facade %1 of building %2")
                        .arg(facade)
                        .arg(QString::fromStdString(doc_->buildings()[static_cast<std::size_t>(building)].id)));
}

void ModelWorkspace::rebuildAll() {
  syncControls();
  if (!view3d_) return;
  view3d_->setModels(doc_->buildings());
  for (const auto& [key, src] : doc_->textures()) applyTexture(key.first, key.second);
  view3d_->setCameras(doc_->cameras());
  // A textured facade: look at its building; otherwise the whole campus.
  view3d_->resetView(doc_->textures().empty() ? -1 : doc_->currentBuilding());
  if (!doc_->buildings().empty()) view3d_->setHighlight(doc_->currentBuilding(), doc_->currentFacade());
  placeholder_->setVisible(false);
}

void ModelWorkspace::applyTexture(int building, int facade) {
  if (!view3d_ || building >= static_cast<int>(view3d_->models().size())) return;
  const bool first = view3d_->textureCount() == 0;
  const FacadeTextureSource* src = doc_->texture(building, facade);
  if (!src) {
    view3d_->clearFacadeTexture(building, facade);
    return;
  }
  model::FacadeTexture tex;
  tex.image = src->image(doc_->showMedian());
  if (src->corners.size() == 4 && (src->image(true).size() == src->image(false).size()))
    tex.corners = src->corners;
  tex.name = "facade_" + std::to_string(facade);
  try {
    view3d_->setFacadeTexture(building, facade, std::move(tex));
    if (first) view3d_->resetView(building);  // the first texture: show it
  } catch (const fl::Error& err) {
    // A degenerate quadrilateral mid-drag: keep the last good placement on screen.
    if (host()) host()->logInfo(tr("texture placement: %1").arg(QString::fromStdString(err.message())));
  }
}

bool ModelWorkspace::loadFootprints(const QString& geojson, double defaultHeight) {
  try {
    io::FeatureCollection fc = io::readGeoJson(geojson.toStdString());
    // RFC 7946 footprints (lon/lat) are modelled in metres of a local frame about them.
    fl::aerial::featuresToLocalMetres(fc);
    std::vector<model::BuildingModel> models;
    for (const io::Feature& f : fc.features) {
      if (f.polygons.empty()) continue;
      const double h = std::isfinite(f.height()) && f.height() > 0 ? f.height() : defaultHeight;
      models.push_back(model::buildingFromFootprints(fc, f.id, h, geojson.toStdString()));
    }
    if (models.empty())
      throw fl::InputError(geojson.toStdString(), "no polygon footprints");
    doc_->setBuildings(std::move(models), geojson);
    if (host()) host()->logInfo(tr("3D model: %1 buildings from %2").arg(doc_->buildings().size()).arg(QFileInfo(geojson).fileName()));
    restoreTextures();
    followSequence(false, true);
    return true;
  } catch (const fl::Error& e) {
    report(tr("Open Footprints"), QString::fromStdString(e.what()));
    return false;
  }
}

bool ModelWorkspace::loadPlan(const QString& planGeojson) {
  try {
    std::ifstream in(planGeojson.toStdString());
    if (!in) throw fl::InputError(planGeojson.toStdString(), "cannot open the file");
    nlohmann::json j;
    try {
      in >> j;
    } catch (const nlohmann::json::exception& e) {
      throw fl::InputError(planGeojson.toStdString(), std::string("not JSON: ") + e.what());
    }
    std::vector<render::CameraMarker> cams;
    for (const auto& f : j.value("features", nlohmann::json::array())) {
      const auto& p = f.value("properties", nlohmann::json::object());
      const auto& g = f.value("geometry", nlohmann::json::object());
      if (p.value("kind", "") != "guard" || g.value("type", "") != "Point") continue;
      const auto c = g.at("coordinates");
      render::CameraMarker m;
      m.position = {c.at(0).get<double>(), c.at(1).get<double>()};
      m.heading_deg = p.value("heading_deg", 0.0);
      m.fov_deg = 60.0;  // the planner's default θ (§3.1.5)
      cams.push_back(m);
    }
    if (cams.empty()) throw fl::InputError(planGeojson.toStdString(), "no guard points (kind \"guard\")");
    doc_->setCameras(std::move(cams), planGeojson);
    return true;
  } catch (const fl::Error& e) {
    report(tr("Open View Plan"), QString::fromStdString(e.what()));
    return false;
  } catch (const nlohmann::json::exception& e) {
    report(tr("Open View Plan"), planGeojson + QStringLiteral(": ") + QString::fromUtf8(e.what()));
    return false;
  }
}

bool ModelWorkspace::assignTextureFiles(const QString& clean, const QString& median) {
  return assignTextureFilesTo(doc_->currentBuilding(), doc_->currentFacade(), clean, median);
}

bool ModelWorkspace::assignTextureFilesTo(int building, int facade, const QString& clean, const QString& median) {
  if (doc_->buildings().empty()) {
    report(tr("Assign Texture"), tr("Open footprints first (Model ▸ Open Footprints…)."));
    return false;
  }
  if (building < 0 || building >= static_cast<int>(doc_->buildings().size()) || facade < 0 ||
      facade >= static_cast<int>(doc_->buildings()[static_cast<std::size_t>(building)].facades.size())) {
    report(tr("Assign Texture"), tr("The facade to texture is gone (new footprints were opened)."));
    return false;
  }
  try {
    FacadeTextureSource s;
    // Through the cache: a file already on another facade is the same image (one GL texture).
    s.clean = files_.load(clean);
    if (!median.isEmpty()) s.median = files_.load(median);
    s.origin = clean;
    s.cleanFile = QFileInfo(clean).absoluteFilePath();
    if (!median.isEmpty()) s.medianFile = QFileInfo(median).absoluteFilePath();
    doc_->undoStack()->push(new SetFacadeTextureCommand(doc_, building, facade, std::move(s),
                                                        tr("Assign Texture %1").arg(QFileInfo(clean).fileName())));
    return true;
  } catch (const fl::Error& e) {
    report(tr("Assign Texture"), QString::fromStdString(e.what()));
    return false;
  }
}

bool ModelWorkspace::assignTextureFileInBackground(const QString& clean) {
  if (doc_->buildings().empty() || !files_.find(clean).empty() || loader_->isBusy())
    return assignTextureFiles(clean);  // nothing to decode (or one decode already runs)
  const FileStamp stamp = stampOf(clean);
  if (!stamp.valid()) return assignTextureFiles(clean);  // reports the missing file
  // The facade chosen now gets the texture, even if the user moves on while it decodes.
  const int building = doc_->currentBuilding(), facade = doc_->currentFacade();
  const std::size_t count = doc_->buildings().size();
  return loader_->start<DecodedTextures>(
      tr("Load Texture"), nullptr,
      [stamp](const fl::JobContext& ctx) { return decodeTextureFiles({stamp}, ctx); },
      [this, clean, building, facade, count](DecodedTextures&& decoded) {
        const bool failed = !decoded.errors.empty();
        const QString why = failed ? decoded.errors.front().second : QString();
        onDecoded(std::move(decoded));
        if (failed) {
          report(tr("Assign Texture"), why);
          return;
        }
        if (doc_->buildings().size() != count) return;  // other footprints meanwhile
        assignTextureFilesTo(building, facade, clean);
      });
}

std::optional<FacadeTextureSource> ModelWorkspace::sequenceTexture(const FacadeTextureSource* old) const {
  const auto& mosaic = session_->sequence()->mosaic();
  if (!mosaic) return std::nullopt;
  FacadeTextureSource s;
  s.median = mosaic->result.median;
  // The clean texture map (inpainting) is the Sequence document's "clean" layer when present.
  if (const Layer* clean = session_->sequence()->layer(QStringLiteral("clean")))
    s.clean = toBgr(clean->image);
  s.origin = QStringLiteral("sequence");
  if (old && old->origin == s.origin && old->image(false).size() == s.image(false).size()) s.corners = old->corners;
  return s;
}

bool ModelWorkspace::assignSequenceTexture() {
  if (doc_->buildings().empty() || !session_->sequence()->mosaic()) {
    report(tr("Use Sequence Result"), tr("Needs footprints and a Sequence mosaic (Ctrl+M)."));
    return false;
  }
  auto s = sequenceTexture(doc_->texture(doc_->currentBuilding(), doc_->currentFacade()));
  doc_->undoStack()->push(new SetFacadeTextureCommand(doc_, doc_->currentBuilding(), doc_->currentFacade(),
                                                      std::move(*s), tr("Use Sequence Texture")));
  return true;
}

void ModelWorkspace::followSequence(bool resultChanged, bool assignCurrent) {
  if (doc_->buildings().empty() || !session_->sequence()->mosaic()) return;
  const cv::Mat& median = session_->sequence()->mosaic()->result.median;
  const Layer* cleanLayer = session_->sequence()->layer(QStringLiteral("clean"));
  bool any = false;
  std::vector<std::pair<ModelDocument::Key, FacadeTextureSource>> changed;
  for (const auto& [key, src] : doc_->textures()) {
    if (src.origin != QStringLiteral("sequence")) continue;
    any = true;
    const bool hasClean = cleanLayer != nullptr;
    // After an undo brought back an older snapshot, only a stale one is replaced.
    if (!resultChanged && src.median.data == median.data && src.clean.empty() != hasClean) continue;
    changed.emplace_back(key, *sequenceTexture(&src));
  }
  // The current facade, untextured: the new result textures it (the first result a user sees).
  const ModelDocument::Key cur(doc_->currentBuilding(), doc_->currentFacade());
  if (assignCurrent && !any && !doc_->texture(cur.first, cur.second)) changed.emplace_back(cur, *sequenceTexture(nullptr));
  for (auto& [key, s] : changed) {
    const bool clean = !s.clean.empty();
    const FacadeTextureSource* was = doc_->texture(key.first, key.second);
    const bool news = !was || was->clean.empty() != s.clean.empty();  // said once per kind
    doc_->setTexture(key.first, key.second, std::move(s));
    if (!host() || !news) continue;
    // The building as the Options' Building box names it (its footprint id).
    const QString building = QString::fromStdString(doc_->buildings()[static_cast<std::size_t>(key.first)].id);
    host()->logInfo(clean ? tr("3D: facade %1 of building %2 shows the Sequence's clean result").arg(key.second).arg(building)
                          : tr("3D: facade %1 of building %2 shows the Sequence's median mosaic (Clean replaces it "
                               "with the clean map)")
                                .arg(key.second)
                                .arg(building));
  }
}

QStringList ModelWorkspace::restoreTextures() {
  QStringList& problems = restoreProblems_;
  problems.clear();
  const auto& buildings = doc_->buildings();
  if (doc_->pendingTextures().empty() || buildings.empty()) return problems;
  std::vector<io::ProjectModelTexture> still;
  std::vector<FileStamp> toDecode;
  for (const io::ProjectModelTexture& e : doc_->pendingTextures()) {
    // The building by its footprint id when that is unique, else by its position.
    int b = -1, matches = 0;
    if (!e.building.empty())
      for (int i = 0; i < static_cast<int>(buildings.size()); ++i)
        if (buildings[static_cast<std::size_t>(i)].id == e.building) {
          if (matches++ == 0) b = i;
        }
    if (matches != 1) b = e.building_index < static_cast<int>(buildings.size()) ? e.building_index : -1;
    const QString what = tr("texture of facade %1 of building %2")
                             .arg(e.facade)
                             .arg(QString::fromStdString(e.building.empty() ? std::to_string(e.building_index) : e.building));
    if (b < 0 || (matches == 0 && !e.building.empty())) {
      problems << tr("%1: no such building in the footprints").arg(what);
      still.push_back(e);
      continue;
    }
    if (e.facade >= static_cast<int>(buildings[static_cast<std::size_t>(b)].facades.size())) {
      problems << tr("%1: the building has only %2 facades")
                      .arg(what)
                      .arg(buildings[static_cast<std::size_t>(b)].facades.size());
      still.push_back(e);
      continue;
    }
    FacadeTextureSource s;
    for (const auto& c : e.corners) s.corners.push_back({c[0], c[1]});
    if (e.source == "sequence") {
      const auto& mosaic = session_->sequence()->mosaic();
      if (!mosaic) {  // waits for the Sequence result (mosaicChanged)
        still.push_back(e);
        continue;
      }
      s.median = mosaic->result.median;
      if (const Layer* clean = session_->sequence()->layer(QStringLiteral("clean"))) s.clean = toBgr(clean->image);
      s.origin = QStringLiteral("sequence");
    } else {
      QStringList missing;
      for (const auto& f : {e.clean, e.median})
        if (!f.empty() && !QFileInfo(QString::fromStdString(f.string())).isFile())
          missing << QString::fromStdString(f.string());
      if (!missing.isEmpty()) {
        problems << tr("%1: %2 not found — use File ▸ Relink Inputs… to say where it is now")
                        .arg(what, missing.join(QStringLiteral(", ")));
        still.push_back(e);
        continue;
      }
      // Decoded images come from the cache; files not decoded yet (or changed since) go to
      // the decode job and the entry waits (pending, the facade untextured) until it lands.
      QStringList failed;
      bool waiting = false;
      for (const auto& f : {e.clean, e.median}) {
        if (f.empty()) continue;
        const QString path = QString::fromStdString(f.string());
        if (const QString why = files_.failure(path); !why.isEmpty()) {
          failed << why;
        } else if (files_.find(path).empty()) {
          waiting = true;
          const FileStamp st = stampOf(path);
          if (std::find(toDecode.begin(), toDecode.end(), st) == toDecode.end()) toDecode.push_back(st);
        }
      }
      if (!failed.isEmpty()) {
        problems << tr("%1: %2").arg(what, failed.join(QStringLiteral("; ")));
        still.push_back(e);
        continue;
      }
      if (waiting) {
        still.push_back(e);
        continue;
      }
      if (!e.clean.empty()) s.clean = files_.find(QString::fromStdString(e.clean.string()));
      if (!e.median.empty()) s.median = files_.find(QString::fromStdString(e.median.string()));
      s.cleanFile = e.clean.empty() ? QString() : QString::fromStdString(e.clean.string());
      s.medianFile = e.median.empty() ? QString() : QString::fromStdString(e.median.string());
      s.origin = !s.cleanFile.isEmpty() ? s.cleanFile : s.medianFile;
    }
    if (!s.corners.empty()) {
      const cv::Size size = s.image(false).size();
      bool inside = s.corners.size() == 4;
      for (const auto& c : s.corners)
        inside = inside && c.x >= -0.5 && c.y >= -0.5 && c.x <= size.width + 0.5 && c.y <= size.height + 0.5;
      if (!inside) {
        problems << tr("%1: the saved corners are outside the %2×%3 texture (the file changed?); "
                       "the whole image is used")
                        .arg(what).arg(size.width).arg(size.height);
        s.corners.clear();
      }
    }
    // Restoring the saved state: not an edit. A facade the user textured meanwhile (while its
    // file decoded) keeps the user's choice.
    if (!doc_->texture(b, e.facade)) doc_->setTexture(b, e.facade, std::move(s));
  }
  doc_->setPendingTextures(std::move(still));
  for (const QString& p : problems)
    if (host()) host()->logInfo(tr("3D model: %1").arg(p));
    else qWarning("3D model: %s", qPrintable(p));
  if (!toDecode.empty()) startDecode(toDecode);
  syncControls();
  return problems;
}

bool ModelWorkspace::texturesLoading() const { return loader_->isBusy() || decodeAgain_; }

bool ModelWorkspace::waitForTextures(int timeoutMs) {
  QElapsedTimer clock;
  clock.start();
  while (texturesLoading()) {
    if (clock.elapsed() > timeoutMs) return false;
    if (!loader_->waitForIdle(std::max(1, timeoutMs - static_cast<int>(clock.elapsed())))) return false;
    QCoreApplication::processEvents(QEventLoop::AllEvents, 10);  // a queued follow-up decode starts
  }
  return true;
}

void ModelWorkspace::startDecode(const std::vector<FileStamp>& files) {
  if (loader_->isBusy()) {  // one decode at a time; what it does not cover follows it
    decodeAgain_ = true;
    return;
  }
  QStringList names;
  for (const FileStamp& f : files) names << QFileInfo(f.path).fileName();
  loader_->start<DecodedTextures>(
      tr("Load Textures"), nullptr,
      [files](const fl::JobContext& ctx) { return decodeTextureFiles(files, ctx); },
      [this](DecodedTextures&& decoded) { onDecoded(std::move(decoded)); });
  if (host()) host()->logInfo(tr("3D model: decoding %1 off the GUI thread").arg(names.join(QStringLiteral(", "))));
}

void ModelWorkspace::onDecoded(DecodedTextures&& decoded) {
  // Upload on the GUI thread: the cache takes the images, then the waiting assignments and the
  // facades of changed files get them (ModelView uploads one GL texture per image).
  for (auto& [stamp, image] : decoded.images) files_.insert(stamp, std::move(image));
  for (auto& [stamp, why] : decoded.errors) files_.insertFailure(stamp, why);
  if (!doc_->pendingTextures().empty()) restoreTextures();
  refreshFromCache();
}

void ModelWorkspace::refreshFromCache(int building, int facade) {
  std::vector<std::pair<ModelDocument::Key, FacadeTextureSource>> changed;
  for (const auto& [key, src] : doc_->textures()) {
    if (building >= 0 && key != ModelDocument::Key(building, facade)) continue;
    FacadeTextureSource s = src;
    bool differs = false;
    auto follow = [&](const QString& file, cv::Mat& image) {
      if (file.isEmpty()) return;
      const cv::Mat now = files_.find(file);
      if (!now.empty() && now.data != image.data) {
        image = now;
        differs = true;
      }
    };
    follow(src.cleanFile, s.clean);
    follow(src.medianFile, s.median);
    if (!differs) continue;
    // A re-cleaned map of another size: corners placed on the old one no longer fit.
    const cv::Size size = s.image(false).size();
    for (const auto& c : s.corners)
      if (c.x < 0 || c.y < 0 || c.x > size.width || c.y > size.height) {
        s.corners.clear();
        break;
      }
    changed.emplace_back(key, std::move(s));
  }
  for (auto& [key, s] : changed) doc_->setTexture(key.first, key.second, std::move(s));
  if (!changed.empty() && building < 0 && host())
    host()->logInfo(tr("3D model: %n facade(s) follow their re-cleaned texture file", nullptr,
                       static_cast<int>(changed.size())));
}

void ModelWorkspace::reloadChangedTextureFiles() {
  std::vector<FileStamp> toDecode;
  for (const auto& [key, src] : doc_->textures())
    for (const QString& file : {src.cleanFile, src.medianFile}) {
      if (file.isEmpty() || !files_.find(file).empty() || !files_.failure(file).isEmpty()) continue;
      const FileStamp st = stampOf(file);
      if (st.valid() && std::find(toDecode.begin(), toDecode.end(), st) == toDecode.end()) toDecode.push_back(st);
    }
  syncWatchedFiles();  // a file replaced by a rename is watched again
  if (!toDecode.empty()) startDecode(toDecode);
}

void ModelWorkspace::syncWatchedFiles() {
  QStringList want;
  std::vector<QString> canonical;
  auto add = [&](const QString& file) {
    if (file.isEmpty()) return;
    const QFileInfo fi(file);
    if (!fi.isFile()) return;
    want << fi.absoluteFilePath();
    canonical.push_back(fi.canonicalFilePath());
  };
  for (const auto& [key, src] : doc_->textures()) {
    add(src.cleanFile);
    add(src.medianFile);
  }
  for (const auto& e : doc_->pendingTextures()) {
    add(QString::fromStdString(e.clean.string()));
    add(QString::fromStdString(e.median.string()));
  }
  const QStringList have = watcher_->files();
  QStringList drop, fresh;
  for (const QString& f : have)
    if (!want.contains(f)) drop << f;
  for (const QString& f : want)
    if (!have.contains(f) && !fresh.contains(f)) fresh << f;
  if (!drop.isEmpty()) watcher_->removePaths(drop);
  if (!fresh.isEmpty()) watcher_->addPaths(fresh);
  // Images no facade uses any more are not kept (4K maps are 24 MB each).
  if (!loader_->isBusy()) files_.retainOnly(canonical);
}

void ModelWorkspace::syncControls() {
  const auto& b = doc_->buildings();
  if (building_->count() != static_cast<int>(b.size())) {
    QSignalBlocker block(building_);
    building_->clear();
    for (const auto& m : b) building_->addItem(QString::fromStdString(m.id));
  }
  {
    QSignalBlocker block(building_);
    building_->setCurrentIndex(b.empty() ? -1 : doc_->currentBuilding());
  }
  {
    QSignalBlocker block(facade_);
    const int n = b.empty() ? 0 : static_cast<int>(b[static_cast<std::size_t>(doc_->currentBuilding())].facades.size());
    facade_->setRange(0, std::max(0, n - 1));
    facade_->setValue(doc_->currentFacade());
  }
  {
    QSignalBlocker block(median_);
    median_->setChecked(doc_->showMedian());
  }
  QString s = tr("%1 buildings, %2 textured facades, %3 cameras")
                  .arg(b.size()).arg(doc_->textures().size()).arg(doc_->cameras().size());
  if (view3d_ && view3d_->framesRendered() > 0)
    s += tr("\nlast frame %1 ms (%2 actors, %3 textures)")
             .arg(view3d_->lastPaintMs(), 0, 'f', 1).arg(view3d_->actorCount()).arg(view3d_->textureCount());
  if (!doc_->pendingTextures().empty())
    s += tr("\n%n saved texture(s) not applied (see the log; File ▸ Relink Inputs… for moved files)", nullptr,
            static_cast<int>(doc_->pendingTextures().size()));
  stats_->setText(s);
}

void ModelWorkspace::addMenus(QMenuBar* bar) {
  QMenu* m = new QMenu(tr("&Model"), bar);
  m->setObjectName(QStringLiteral("modelMenu"));
  QList<QAction*> actions = bar->actions();
  bar->insertMenu(actions.isEmpty() ? nullptr : actions.last(), m);  // before Help
  addOpenFileAction(m, this, "model.openFootprints", tr("Open &Footprints…"), tr("Footprints"),
                    tr("GeoJSON (*.geojson *.json)"), [this](const QString& f) { loadFootprints(f); });
  addOpenFileAction(m, this, "model.openPlan", tr("Open View &Plan…"), tr("View Plan"), tr("GeoJSON (*.geojson *.json)"),
                    [this](const QString& f) { loadPlan(f); });
  m->addSeparator();
  addOpenFileAction(m, this, "model.assignTexture", tr("&Assign Texture to Facade…"), tr("Clean Texture Map"),
                    tr("Images (*.png *.jpg *.jpeg *.tif *.tiff)"),
                    [this](const QString& f) { assignTextureFileInBackground(f); });
  QAction* seq = m->addAction(tr("Use &Sequence Result on Facade"));
  seq->setObjectName(QStringLiteral("model.useSequence"));
  connect(seq, &QAction::triggered, this, &ModelWorkspace::assignSequenceTexture);
  QAction* clear = m->addAction(tr("&Remove Facade Texture"));
  clear->setObjectName(QStringLiteral("model.removeTexture"));
  connect(clear, &QAction::triggered, this, [this] {
    if (!doc_->texture(doc_->currentBuilding(), doc_->currentFacade())) return;
    doc_->undoStack()->push(new SetFacadeTextureCommand(doc_, doc_->currentBuilding(), doc_->currentFacade(),
                                                        std::nullopt, tr("Remove Facade Texture")));
  });
  QAction* med = m->addAction(tr("Show &Median Instead of Clean"));
  med->setObjectName(QStringLiteral("model.showMedian"));
  med->setCheckable(true);
  connect(med, &QAction::toggled, doc_, &ModelDocument::setShowMedian);
  connect(doc_, &ModelDocument::showMedianChanged, med, &QAction::setChecked);
  m->addSeparator();
  QAction* reset = m->addAction(tr("Reset &Camera"));
  reset->setObjectName(QStringLiteral("model.resetCamera"));
  connect(reset, &QAction::triggered, this, [this] {
    if (view3d_) view3d_->resetView();
  });
  QAction* shot = m->addAction(tr("Save 3D &Screenshot…"));
  shot->setObjectName(QStringLiteral("model.screenshot"));
  connect(shot, &QAction::triggered, this, [this] {
    if (!view3d_) return;
    const QString f = chooseSaveFile(this, tr("3D Screenshot"), QStringLiteral("model.png"), tr("PNG (*.png)"));
    if (!f.isEmpty() && !view3d_->screenshot().save(f, "PNG")) report(tr("Save 3D Screenshot"), tr("%1: cannot write").arg(f));
  });
  QAction* exp = m->addAction(tr("&Export Building…"));
  exp->setObjectName(QStringLiteral("model.export"));
  connect(exp, &QAction::triggered, this, [this] {
    if (!view3d_ || view3d_->models().empty()) return;
    const QString f = chooseSaveFile(this, tr("Export Building"), QStringLiteral("building.glb"), tr("glTF binary (*.glb);;Wavefront OBJ (*.obj)"));
    if (f.isEmpty()) return;
    try {
      model::writeModel(view3d_->models()[static_cast<std::size_t>(doc_->currentBuilding())], f.toStdString());
      if (host()) host()->logInfo(tr("exported %1").arg(f));
    } catch (const fl::Error& e) {
      report(tr("Export Building"), QString::fromStdString(e.what()));
    }
  });
  if (QMenu* ex = host() ? host()->menu(QStringLiteral("export")) : nullptr) {
    ex->addSection(tr("3D Model"));
    ex->addActions({exp, shot});
  }
}

}  // namespace fl::ui
