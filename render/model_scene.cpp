#include "render/model_scene.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <map>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCellPicker.h>
#include <vtkFloatArray.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>
#include <vtkTexture.h>
#include <vtkUnsignedCharArray.h>
#include <vtkWindowToImageFilter.h>

#include "engine/core/error.h"
#include "engine/model/export.h"

namespace fl::render {

namespace {

// BGR cv::Mat -> RGB vtkImageData (VTK's rows go bottom-up).
vtkSmartPointer<vtkImageData> toVtkImage(const cv::Mat& bgr) {
  auto img = vtkSmartPointer<vtkImageData>::New();
  img->SetDimensions(bgr.cols, bgr.rows, 1);
  img->AllocateScalars(VTK_UNSIGNED_CHAR, 3);
  auto* dst = static_cast<unsigned char*>(img->GetScalarPointer());
  const std::size_t row = static_cast<std::size_t>(bgr.cols) * 3;
  for (int y = 0; y < bgr.rows; ++y) {
    cv::Mat dstRow(1, bgr.cols, CV_8UC3, dst + static_cast<std::size_t>(bgr.rows - 1 - y) * row);
    cv::cvtColor(bgr.row(y), dstRow, cv::COLOR_BGR2RGB);
  }
  return img;
}

// The triangles of `groups` as unshared vertices with per-corner texture coordinates; the
// group (facade index) of each cell goes to `cellGroups` (for picking).
vtkSmartPointer<vtkPolyData> polyOf(const model::BuildingModel& m, cv::Point2d offset,
                                    const std::vector<int>& groups, std::vector<int>* cellGroups) {
  vtkNew<vtkPoints> pts;
  vtkNew<vtkFloatArray> tc;
  tc->SetNumberOfComponents(2);
  tc->SetName("TCoords");
  vtkNew<vtkFloatArray> normals;
  normals->SetNumberOfComponents(3);
  normals->SetName("Normals");
  vtkNew<vtkCellArray> cells;
  for (const auto& t : m.triangles) {
    if (std::find(groups.begin(), groups.end(), t.group) == groups.end()) continue;
    const cv::Point3d n = model::triangleNormal(m, t);
    vtkIdType ids[3];
    for (std::size_t k = 0; k < 3; ++k) {
      const cv::Point3d& p = m.vertices[static_cast<std::size_t>(t.v[k])];
      const cv::Point2d& uv = m.uvs[static_cast<std::size_t>(t.t[k])];
      ids[k] = pts->InsertNextPoint(p.x + offset.x, p.y + offset.y, p.z);
      tc->InsertNextTuple2(uv.x, uv.y);
      normals->InsertNextTuple3(n.x, n.y, n.z);  // flat shading: one normal per facade
    }
    cells->InsertNextCell(3, ids);
    cellGroups->push_back(t.group);
  }
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(pts);
  poly->SetPolys(cells);
  poly->GetPointData()->SetTCoords(tc);
  poly->GetPointData()->SetNormals(normals);
  return poly;
}

// Unlit polylines (`lines` over `pts`) drawn `width` px wide in one colour: the camera
// frusta and the selection frame.
vtkSmartPointer<vtkActor> lineActor(vtkPoints* pts, vtkCellArray* lines, const std::array<double, 3>& rgb,
                                    double width) {
  vtkNew<vtkPolyData> poly;
  poly->SetPoints(pts);
  poly->SetLines(lines);
  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputData(poly);
  auto actor = vtkSmartPointer<vtkActor>::New();
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(rgb[0], rgb[1], rgb[2]);
  actor->GetProperty()->LightingOff();
  actor->GetProperty()->SetLineWidth(width);
  return actor;
}

}  // namespace

struct ModelScene::Impl {
  vtkRenderer* renderer = nullptr;
  std::vector<std::vector<vtkSmartPointer<vtkActor>>> buildingActors;
  vtkSmartPointer<vtkActor> cameras;
  vtkSmartPointer<vtkActor> highlight;
  // Per building actor: its building and the facade group of each of its cells.
  std::map<vtkActor*, std::pair<int, std::vector<int>>> cellGroups;
  vtkNew<vtkCellPicker> picker;
  // One GL texture per distinct image buffer (a campus often repeats a texture). The entry
  // holds the cv::Mat so its buffer (the key) cannot be freed and reused by another image.
  std::map<const uchar*, std::pair<cv::Mat, vtkSmartPointer<vtkTexture>>> textures;

  vtkTexture* textureFor(const cv::Mat& image) {
    auto it = textures.find(image.data);
    if (it != textures.end()) return it->second.second;
    auto tex = vtkSmartPointer<vtkTexture>::New();
    tex->SetInputData(toVtkImage(image));
    tex->InterpolateOn();
    tex->MipmapOn();  // 4K facades seen small: no shimmering
    tex->RepeatOff();
    tex->EdgeClampOn();
    textures[image.data] = {image, tex};
    return tex;
  }

  void addActor(int building, std::vector<vtkSmartPointer<vtkActor>>& out,
                const model::BuildingModel& m, cv::Point2d off, const std::vector<int>& groups,
                const double* rgb, vtkTexture* tex) {
    std::vector<int> groupOfCell;
    vtkSmartPointer<vtkPolyData> poly = polyOf(m, off, groups, &groupOfCell);
    if (poly->GetNumberOfCells() == 0) return;
    vtkNew<vtkPolyDataMapper> mapper;
    mapper->SetInputData(poly);
    mapper->ScalarVisibilityOff();
    auto actor = vtkSmartPointer<vtkActor>::New();
    actor->SetMapper(mapper);
    actor->GetProperty()->SetColor(rgb[0], rgb[1], rgb[2]);
    // Textured facades show their colours mostly as they are (ambient high): a texture map is
    // a photograph, already lit.
    actor->GetProperty()->SetAmbient(tex ? 0.55 : 0.4);
    actor->GetProperty()->SetDiffuse(tex ? 0.45 : 0.65);
    if (tex) actor->SetTexture(tex);
    renderer->AddActor(actor);
    picker->AddPickList(actor);
    cellGroups[actor.GetPointer()] = {building, std::move(groupOfCell)};
    out.push_back(actor);
  }

  void clearBuilding(std::size_t b) {
    for (auto& a : buildingActors[b]) {
      renderer->RemoveActor(a);
      picker->DeletePickList(a);
      cellGroups.erase(a.GetPointer());
    }
    buildingActors[b].clear();
  }
};

ModelScene::ModelScene(vtkRenderer* renderer) : d_(std::make_unique<Impl>()) {
  d_->renderer = renderer;
  d_->picker->PickFromListOn();  // buildings only, not the camera frustums or the highlight
  d_->picker->SetTolerance(0.0005);
}

ModelScene::~ModelScene() {
  for (std::size_t b = 0; b < d_->buildingActors.size(); ++b) d_->clearBuilding(b);
  if (d_->cameras) d_->renderer->RemoveActor(d_->cameras);
  if (d_->highlight) d_->renderer->RemoveActor(d_->highlight);
}

void ModelScene::setModels(std::vector<model::BuildingModel> models) {
  for (std::size_t b = 0; b < d_->buildingActors.size(); ++b) d_->clearBuilding(b);
  d_->textures.clear();
  models_ = std::move(models);
  base_ = models_.empty() ? cv::Point2d() : models_.front().origin;
  d_->buildingActors.assign(models_.size(), {});
  for (int b = 0; b < static_cast<int>(models_.size()); ++b) updateBuilding(b);
  setHighlight(-1, -1);
}

void ModelScene::updateBuilding(int b) {
  const auto bi = static_cast<std::size_t>(b);
  const model::BuildingModel& m = models_.at(bi);
  d_->clearBuilding(bi);
  const cv::Point2d off = m.origin - base_;
  std::vector<int> plain;
  for (int f = 0; f < static_cast<int>(m.facades.size()); ++f)
    if (!m.textures.count(f)) plain.push_back(f);
  auto& out = d_->buildingActors[bi];
  d_->addActor(b, out, m, off, plain, model::kNeutralWall, nullptr);
  d_->addActor(b, out, m, off, {m.roofGroup()}, model::kRoof, nullptr);
  const double white[3] = {1, 1, 1};
  for (const auto& [f, t] : m.textures)
    d_->addActor(b, out, m, off, {f}, white, d_->textureFor(t.image));
  // Textures no facade uses any more (a re-placed texture was re-rectified) are dropped.
  std::map<const uchar*, bool> used;
  for (const auto& mm : models_)
    for (const auto& [f, t] : mm.textures) used[t.image.data] = true;
  for (auto it = d_->textures.begin(); it != d_->textures.end();)
    it = used.count(it->first) ? std::next(it) : d_->textures.erase(it);
}

void ModelScene::setCameras(const std::vector<CameraMarker>& cameras) {
  if (d_->cameras) d_->renderer->RemoveActor(d_->cameras);
  d_->cameras = nullptr;
  cameraCount_ = static_cast<int>(cameras.size());
  if (cameras.empty()) return;
  vtkNew<vtkPoints> pts;
  vtkNew<vtkCellArray> lines;
  for (const CameraMarker& c : cameras) {
    const double h = c.heading_deg * std::numbers::pi / 180.0;
    const cv::Vec3d fwd(std::sin(h), std::cos(h), 0), right(std::cos(h), -std::sin(h), 0),
        up(0, 0, 1);
    const double half = std::tan(c.fov_deg * std::numbers::pi / 360.0) * c.range;
    const double halfV = half * 0.75;  // 4:3 frame
    const cv::Vec3d apex(c.position.x - base_.x, c.position.y - base_.y, c.eye_height);
    const vtkIdType a = pts->InsertNextPoint(apex[0], apex[1], apex[2]);
    vtkIdType corner[4];
    const double sx[4] = {-1, 1, 1, -1}, sy[4] = {1, 1, -1, -1};
    for (int k = 0; k < 4; ++k) {
      const cv::Vec3d p = apex + fwd * c.range + right * (sx[k] * half) + up * (sy[k] * halfV);
      corner[k] = pts->InsertNextPoint(p[0], p[1], p[2]);
      const vtkIdType edge[2] = {a, corner[k]};
      lines->InsertNextCell(2, edge);
    }
    const vtkIdType ring[5] = {corner[0], corner[1], corner[2], corner[3], corner[0]};
    lines->InsertNextCell(5, ring);
  }
  d_->cameras = lineActor(pts, lines, {0.85, 0.12, 0.10}, 1.5);
  d_->renderer->AddActor(d_->cameras);
}

ModelScene::Pick ModelScene::pick(double x, double y) const {
  Pick out;
  if (!d_->renderer->GetRenderWindow()) return out;
  if (d_->picker->Pick(x, y, 0.0, d_->renderer) == 0) return out;
  auto* actor = d_->picker->GetActor();
  const auto it = d_->cellGroups.find(actor);
  const vtkIdType cell = d_->picker->GetCellId();
  if (it == d_->cellGroups.end() || cell < 0 ||
      cell >= static_cast<vtkIdType>(it->second.second.size()))
    return out;
  out.building = it->second.first;
  const int group = it->second.second[static_cast<std::size_t>(cell)];
  const auto& m = models_.at(static_cast<std::size_t>(out.building));
  out.facade = group < static_cast<int>(m.facades.size()) ? group : -1;
  return out;
}

void ModelScene::setHighlight(int building, int facade) {
  if (d_->highlight) d_->renderer->RemoveActor(d_->highlight);
  d_->highlight = nullptr;
  highlight_ = {};
  if (building < 0 || building >= static_cast<int>(models_.size())) return;
  const model::BuildingModel& m = models_[static_cast<std::size_t>(building)];
  if (facade < 0 || facade >= static_cast<int>(m.facades.size())) return;
  highlight_ = {building, facade};
  const model::Facade& f = m.facades[static_cast<std::size_t>(facade)];
  const cv::Point2d off = m.origin - base_;
  // 5 cm outside the wall (no depth fighting with the facade), framing it.
  const double e = 0.05;
  const cv::Point2d n(f.normal.x * e, f.normal.y * e);
  const cv::Point2d a = f.a + off + n, b = f.b + off + n;
  vtkNew<vtkPoints> pts;
  pts->InsertNextPoint(a.x, a.y, e);
  pts->InsertNextPoint(b.x, b.y, e);
  pts->InsertNextPoint(b.x, b.y, m.height - e);
  pts->InsertNextPoint(a.x, a.y, m.height - e);
  vtkNew<vtkCellArray> lines;
  const vtkIdType ring[5] = {0, 1, 2, 3, 0};
  lines->InsertNextCell(5, ring);
  d_->highlight = lineActor(pts, lines, {1.0, 0.84, 0.0}, 4.0);  // selection yellow
  d_->highlight->PickableOff();
  d_->renderer->AddActor(d_->highlight);
}

void ModelScene::setDefaultView(int building) {
  vtkCamera* cam = d_->renderer->GetActiveCamera();
  cam->SetFocalPoint(0, 0, 0);
  cam->SetPosition(-1.0, -1.6, 0.9);
  cam->SetViewUp(0, 0, 1);
  if (building >= 0 && building < static_cast<int>(models_.size())) {
    const model::BuildingModel& m = models_[static_cast<std::size_t>(building)];
    const cv::Point2d off = m.origin - base_;
    double b[6] = {1e300, -1e300, 1e300, -1e300, 0, m.height};
    for (const auto& v : m.vertices) {
      b[0] = std::min(b[0], v.x + off.x), b[1] = std::max(b[1], v.x + off.x);
      b[2] = std::min(b[2], v.y + off.y), b[3] = std::max(b[3], v.y + off.y);
    }
    d_->renderer->ResetCamera(b);
  } else {
    d_->renderer->ResetCamera();
    cam->Zoom(1.15);
  }
  d_->renderer->ResetCameraClippingRange();
}

int ModelScene::actorCount() const {
  int n = d_->cameras ? 1 : 0;
  for (const auto& v : d_->buildingActors) n += static_cast<int>(v.size());
  return n;
}

int ModelScene::textureCount() const { return static_cast<int>(d_->textures.size()); }

namespace {
double cpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

void requireDisplay(const char* where) {
  const char* display = std::getenv("DISPLAY");
  if (!display || !*display)
    throw Error(where, "the offscreen render needs an X display (no DISPLAY is set); run under "
                       "xvfb-run");
}
}  // namespace

RenderTiming timeRenderOffscreen(const std::vector<model::BuildingModel>& models, cv::Size size,
                                 int frames) {
  requireDisplay("bench model");
  using Clock = std::chrono::steady_clock;
  vtkNew<vtkRenderer> renderer;
  renderer->SetBackground(0.93, 0.94, 0.96);
  vtkNew<vtkRenderWindow> window;
  window->SetOffScreenRendering(1);
  window->SetMultiSamples(0);
  window->SetSize(size.width, size.height);
  window->AddRenderer(renderer);
  RenderTiming t;
  {
    ModelScene scene(renderer);
    scene.setModels(models);
    scene.setDefaultView();
    t.actors = scene.actorCount();
    t.textures = scene.textureCount();
    auto t0 = Clock::now();
    window->Render();
    window->WaitForCompletion();  // llvmpipe rasterizes on its own threads
    t.first_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (const char* r = window->ReportCapabilities()) {
      const std::string caps = r;
      const auto at = caps.find("OpenGL renderer string:");
      if (at != std::string::npos) {
        const auto end = caps.find('\n', at);
        t.renderer = caps.substr(at + 24, end == std::string::npos ? std::string::npos : end - at - 24);
      }
    }
    for (int i = 0; i < frames; ++i) {
      renderer->GetActiveCamera()->Azimuth(360.0 / std::max(1, frames));
      renderer->ResetCameraClippingRange();
      t0 = Clock::now();
      const double c0 = cpuMs();
      window->Render();
      window->WaitForCompletion();
      t.frame_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      t.frame_cpu_ms.push_back(cpuMs() - c0);
    }
  }
  window->Finalize();
  return t;
}

cv::Mat renderModelsOffscreen(const std::vector<model::BuildingModel>& models,
                              const std::vector<CameraMarker>& cameras, cv::Size size) {
  requireDisplay("--screenshot");
  if (size.width < 16 || size.height < 16 || size.width > 8192 || size.height > 8192)
    throw Error("--screenshot", "size must be between 16 and 8192 pixels per side");
  vtkNew<vtkRenderer> renderer;
  renderer->SetBackground(0.93, 0.94, 0.96);
  renderer->SetBackground2(0.62, 0.70, 0.80);
  renderer->GradientBackgroundOn();
  vtkNew<vtkRenderWindow> window;
  window->SetOffScreenRendering(1);
  window->SetMultiSamples(0);
  window->SetSize(size.width, size.height);
  window->AddRenderer(renderer);
  cv::Mat bgr;
  {
    ModelScene scene(renderer);
    scene.setModels(models);
    scene.setCameras(cameras);
    scene.setDefaultView();
    window->Render();
    vtkNew<vtkWindowToImageFilter> grab;
    grab->SetInput(window);
    grab->SetInputBufferTypeToRGB();
    grab->ReadFrontBufferOff();
    grab->Update();
    vtkImageData* img = grab->GetOutput();
    const int* dim = img->GetDimensions();
    if (dim[0] != size.width || dim[1] != size.height)
      throw Error("--screenshot", "the offscreen render returned " + std::to_string(dim[0]) + "x" +
                                      std::to_string(dim[1]) + " pixels");
    const cv::Mat rgb(dim[1], dim[0], CV_8UC3, img->GetScalarPointer());
    cv::flip(rgb, bgr, 0);  // VTK's rows go bottom-up
    cv::cvtColor(bgr, bgr, cv::COLOR_RGB2BGR);
  }
  window->Finalize();
  return bgr;
}

}  // namespace fl::render
