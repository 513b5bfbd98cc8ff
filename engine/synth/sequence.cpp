#include "engine/synth/sequence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/io/image_io.h"
#include "engine/synth/facade.h"
#include "engine/synth/occluders.h"
#include "engine/synth/photo_sequence.h"
#include "engine/synth/render.h"

namespace fl::synth {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kFacadeDepth = 20.0;    // metres from the camera path to the wall
constexpr double kCameraHeight = 4.5;    // metres above the ground (world Y is down)
constexpr double kPitchUp = 8.0;         // degrees, looking up at the facade
constexpr double kYaw = 5.0;             // degrees, constant slight obliqueness

// Depth ranges per kind (metres, facade at 20 m): the tree and pole sweep across the facade
// (minority occlusion), the car close to the wall moves little against it (majority and
// unanimous in its middle), the sign hangs on the wall (unanimous).
struct KindSpec {
  OccluderKind kind;
  double dmin, dmax;
};
constexpr KindSpec kKinds[] = {{OccluderKind::Tree, 7.0, 10.0},   {OccluderKind::Van, 17.8, 18.4},
                               {OccluderKind::Sign, 19.4, 19.75}, {OccluderKind::Pole, 10.0, 14.0},
                               {OccluderKind::Tree, 6.0, 12.0},   {OccluderKind::Car, 15.0, 18.5},
                               {OccluderKind::Pole, 6.0, 15.0},   {OccluderKind::Sign, 19.0, 19.8}};
constexpr int kKindCount = sizeof(kKinds) / sizeof(kKinds[0]);

std::string frameName(int i) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frame_%03d.png", i);
  return buf;
}

}  // namespace

void SequenceOptions::Check() const {
  require(frames >= 2 && frames <= 255, "frames", "must be in [2, 255]");
  require(width >= 160 && width <= 1920, "width", "must be in [160, 1920]");
  require(height >= 100 && height <= 1440, "height", "must be in [100, 1440]");
  require(width <= 3 * height && height <= 2 * width, "width",
          "aspect ratio width:height must be between 1:2 and 3:1");
  require(occluders >= 0 && occluders <= 32, "occluders", "must be in [0, 32]");
  require(rows >= 1 && rows <= 8, "rows", "must be in [1, 8]");
  require(gain_jitter >= 0 && gain_jitter <= 0.3, "gain_jitter", "must be in [0, 0.3]");
  require(noise_sigma >= 0 && noise_sigma <= 30, "noise_sigma", "must be in [0, 30]");
}

void countVisibility(const std::vector<SequenceFrame>& frames, cv::Size frameSize,
                     cv::Size mosaicSize, cv::Mat& coverage, cv::Mat& visible) {
  coverage = cv::Mat(mosaicSize, CV_8U, cv::Scalar(0));
  visible = cv::Mat(mosaicSize, CV_8U, cv::Scalar(0));
  const cv::Mat ones(frameSize, CV_8U, cv::Scalar(1));
  for (const auto& f : frames) {
    cv::Mat inside, mask;
    cv::warpPerspective(ones, inside, cv::Mat(f.to_mosaic), mosaicSize, cv::INTER_NEAREST,
                        cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::warpPerspective(f.occluder_mask, mask, cv::Mat(f.to_mosaic), mosaicSize,
                        cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(255));
    coverage += inside;
    cv::Mat seen = (mask == 0) & (inside > 0);  // 255 where the facade was seen
    cv::add(visible, cv::Scalar(1), visible, seen);
  }
}

namespace {

// The walk; the wall is `photo` when given (else the procedural facade), the occluders all
// trees when denseTrees.
SyntheticSequence generate(const SequenceOptions& o, const cv::Mat* photo, bool denseTrees, const JobContext& ctx) {
  o.Check();
  Rng rng(o.seed);
  const int N = o.frames;
  const cv::Size frameSize(o.width, o.height);
  const double f = 0.7 * o.width;
  const cv::Matx33d K(f, 0, o.width / 2.0, 0, f, o.height / 2.0, 0, 0, 1);
  const double D = kFacadeDepth;
  const double viewW = o.width / f * D;          // metres of facade across one frame
  const double travel = 1.2 * viewW;             // mosaic ~2.2 frames wide

  // Cameras: a 1-D scan along X with jitter (§4.1.1 "rough 1-D scanning motion").
  ctx.setProgress(0.0, "cameras");
  std::vector<PinholeCamera> cams(static_cast<std::size_t>(N));
  for (int t = 0; t < N; ++t) {
    PinholeCamera& c = cams[static_cast<std::size_t>(t)];
    c.K = K;
    c.C = cv::Vec3d(travel * t / (N - 1) - travel / 2 + rng.normal(0, 0.08),
                    -kCameraHeight + rng.normal(0, 0.12), rng.normal(0, 0.15));
    c.R = rotationYawPitchRoll((kYaw + rng.normal(0, 0.4)) * kDeg,
                               (-kPitchUp + rng.normal(0, 0.4)) * kDeg, rng.normal(0, 0.3) * kDeg);
  }

  // Facade extent seen by the frames (image corners intersected with the plane Z = D).
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  for (const auto& c : cams) {
    const geometry::Homography Hp = planeToImage(c, D, {0, 0}, 1.0);  // plane metres -> image
    const cv::Rect2d b = geometry::mappedBounds(Hp.inv(), frameSize);
    xmin = std::min(xmin, b.x);
    xmax = std::max(xmax, b.x + b.width);
    ymin = std::min(ymin, b.y);
    ymax = std::max(ymax, b.y + b.height);
  }

  cv::Mat texImage;
  cv::Point2d texOrigin;
  double ppm = 0.0;
  if (photo) {
    // The photo's height spans what the frames see of the wall (and a margin); where the walk
    // sees more than its width, it is mirrored sideways.
    const double spanY = 1.1 * (ymax - ymin), spanX = 1.1 * (xmax - xmin);
    // No finer than the procedural texture (1.25 x the frames' resolution at the wall): a
    // bilinear render of a much finer texture aliases.
    cv::Mat p = *photo;
    const double fine = 1.25 * f / D * spanY;
    if (p.rows > fine) cv::resize(*photo, p, {}, fine / p.rows, fine / p.rows, cv::INTER_AREA);
    ppm = p.rows / spanY;
    const int need = static_cast<int>(std::ceil(spanX * ppm));
    // BORDER_REFLECT adds at most one width per side; repeated until wide enough.
    while (p.cols < need) {
      const int add = std::min(p.cols - 1, std::max(1, (need - p.cols + 1) / 2));
      cv::Mat wide;
      cv::copyMakeBorder(p, wide, 0, 0, add, add, cv::BORDER_REFLECT);
      p = wide;
    }
    p.convertTo(texImage, CV_32FC3);
    texOrigin = {(xmin + xmax) / 2 - p.cols / ppm / 2, (ymin + ymax) / 2 - p.rows / ppm / 2};
    ctx.setProgress(0.05, "facade texture");
  } else {
    FacadeOptions fo;
    fo.rows = o.rows;
    fo.sky_height = 5.0;
    fo.pavement_height = 2.5;
    fo.pixels_per_metre = 1.25 * f / D;  // a bit finer than the frames at the wall
    fo.cols = static_cast<int>(
        std::ceil((xmax - xmin + 6.0 - 2 * fo.side_margin) / fo.column_spacing));
    fo.cols = std::clamp(fo.cols, 1, 80);
    fo.seed = rng.split();
    ctx.setProgress(0.05, "facade texture");
    const FacadeTexture tex = generateFacade(fo);
    const cv::Size2d texM = facadeSizeMetres(fo);
    // Texture placement: centred on the seen extent; the building's foot on the ground (Y = 0).
    texOrigin = cv::Point2d((xmin + xmax) / 2 - texM.width / 2, -(texM.height - fo.pavement_height));
    ppm = fo.pixels_per_metre;
    texImage = tex.image;
  }

  // Occluders, placed in front of facade points spread over the scanned extent (as seen from
  // the middle of the path, so that each one crosses the mosaic).
  SyntheticSequence seq;
  seq.facade_depth = D;
  struct Placed {
    OccluderSprite sprite;
    SequenceOccluder info;
  };
  std::vector<Placed> placed;
  for (int k = 0; k < o.occluders; ++k) {
    const KindSpec spec = denseTrees ? KindSpec{OccluderKind::Tree, 5.0, 12.0} : kKinds[k % kKindCount];
    const double d = rng.uniform(spec.dmin, spec.dmax);
    Placed p;
    p.sprite = denseTrees && k % 2 == 1 ? makeBranchyTree(1.3 * f / d, rng.split())
                                        : makeOccluder(spec.kind, 1.3 * f / d, rng.split());
    const double span = xmax - xmin;
    const double slot = (k + 0.5) / std::max(1, o.occluders);
    const double target = xmin + span * (0.18 + 0.64 * slot) + rng.uniform(-0.04, 0.04) * span;
    const double cx = target * d / D;  // the camera path is centred on X = 0
    double bottom = 0.0;               // on the ground
    if (spec.kind == OccluderKind::Sign) bottom = -rng.uniform(3.0, 4.2);  // hangs on the wall
    p.info.kind = toString(spec.kind);
    p.info.depth = d;
    p.info.width_m = p.sprite.width_m;
    p.info.height_m = p.sprite.height_m;
    p.info.origin = {cx - p.sprite.width_m / 2, bottom - p.sprite.height_m};
    placed.push_back(std::move(p));
  }
  std::stable_sort(placed.begin(), placed.end(),
                   [](const Placed& a, const Placed& b) { return a.info.depth > b.info.depth; });
  for (const auto& p : placed) seq.occluders.push_back(p.info);

  // Mosaic frame: reference camera's image plus padding for every footprint.
  seq.reference = (N + 1) / 2 - 1;  // ceil(N/2) - 1
  std::vector<geometry::Homography> texToImg(static_cast<std::size_t>(N));
  for (int t = 0; t < N; ++t)
    texToImg[static_cast<std::size_t>(t)] =
        planeToImage(cams[static_cast<std::size_t>(t)], D, texOrigin, ppm);
  const geometry::Homography texToRef = texToImg[static_cast<std::size_t>(seq.reference)];
  std::vector<geometry::Homography> toRef(static_cast<std::size_t>(N));
  double mx0 = 1e300, my0 = 1e300, mx1 = -1e300, my1 = -1e300;
  for (int t = 0; t < N; ++t) {
    const auto ti = static_cast<std::size_t>(t);
    toRef[ti] = geometry::normalized(texToRef * texToImg[ti].inv());
    const cv::Rect2d b = geometry::mappedBounds(toRef[ti], frameSize);
    mx0 = std::min(mx0, b.x);
    my0 = std::min(my0, b.y);
    mx1 = std::max(mx1, b.x + b.width);
    my1 = std::max(my1, b.y + b.height);
  }
  seq.offset = {-std::floor(mx0), -std::floor(my0)};
  seq.mosaic_size = cv::Size(static_cast<int>(std::ceil(mx1 + seq.offset.x)),
                             static_cast<int>(std::ceil(my1 + seq.offset.y)));
  const geometry::Homography T = geometry::translation(seq.offset.x, seq.offset.y);

  // Frames.
  for (int t = 0; t < N; ++t) {
    ctx.throwIfCancelled();
    ctx.setProgress(0.1 + 0.8 * t / N, "rendering frames");
    const auto ti = static_cast<std::size_t>(t);
    const PinholeCamera& cam = cams[ti];
    cv::Mat canvas = renderPlane(texImage, texToImg[ti], frameSize);
    cv::Mat cover(frameSize, CV_32F, cv::Scalar(0));
    for (const auto& p : placed)
      compositeSprite(canvas, cover, p.sprite.sprite,
                      planeToImage(cam, p.info.depth, p.info.origin, p.sprite.pixels_per_metre));
    SequenceFrame fr;
    fr.name = frameName(t);
    const double g = 1.0 + rng.uniform(-o.gain_jitter, o.gain_jitter);
    for (int ch = 0; ch < 3; ++ch) fr.gain[ch] = g * (1.0 + rng.uniform(-0.01, 0.01));
    // Gain, then sensor noise (cv::RNG: a fixed, documented generator, seeded from ours).
    cv::multiply(canvas, cv::Scalar(fr.gain[0], fr.gain[1], fr.gain[2]), canvas);
    cv::RNG noise(rng.split());
    if (o.noise_sigma > 0) {
      cv::Mat n(canvas.size(), CV_32FC3);
      noise.fill(n, cv::RNG::NORMAL, 0.0, o.noise_sigma);
      canvas += n;
    }
    fr.image = toBgr8(canvas);
    fr.occluder_mask = cover >= 0.5f;
    fr.to_mosaic = geometry::normalized(T * toRef[ti]);
    seq.frames.push_back(std::move(fr));
  }

  // Truth: clean facade in mosaic coordinates, counts.
  ctx.setProgress(0.92, "ground truth");
  countVisibility(seq.frames, frameSize, seq.mosaic_size, seq.coverage, seq.occlusion_count);
  cv::Mat facadeF = renderPlane(texImage, T * texToRef, seq.mosaic_size);
  seq.facade = toBgr8(facadeF);
  seq.facade.setTo(cv::Scalar::all(0), seq.coverage == 0);

  std::size_t covered = 0, c0 = 0, cmin = 0, cmaj = 0, call = 0;
  for (int y = 0; y < seq.mosaic_size.height; ++y) {
    const auto* cv_ = seq.coverage.ptr<std::uint8_t>(y);
    const auto* vis = seq.occlusion_count.ptr<std::uint8_t>(y);
    for (int x = 0; x < seq.mosaic_size.width; ++x) {
      if (cv_[x] == 0) continue;
      ++covered;
      const int hidden = cv_[x] - vis[x];
      if (hidden == 0) ++c0;
      else if (hidden == cv_[x]) ++call;
      else if (2 * hidden < cv_[x]) ++cmin;
      else ++cmaj;
    }
  }
  const double n = std::max<std::size_t>(1, covered);
  seq.stats = {c0 / n, cmin / n, cmaj / n, call / n};
  ctx.setProgress(1.0, "done");
  return seq;
}

}  // namespace

SyntheticSequence generateSequence(const SequenceOptions& o, const JobContext& ctx) {
  return generate(o, nullptr, false, ctx);
}

void PhotoSequenceOptions::Check() const { sequence.Check(); }

SyntheticSequence generatePhotoSequence(const cv::Mat& photo, const PhotoSequenceOptions& options,
                                        const JobContext& ctx) {
  options.Check();
  if (photo.empty() || photo.type() != CV_8UC3 || photo.cols < 64 || photo.rows < 64)
    throw InputError("photo", "the facade photo must be an 8-bit colour image of at least 64x64 pixels");
  return generate(options.sequence, &photo, options.dense_trees, ctx);
}

nlohmann::json sequenceTruthJson(const SyntheticSequence& seq) {
  nlohmann::json j;
  j["reference"] = seq.reference;
  j["mosaic_size"] = {seq.mosaic_size.width, seq.mosaic_size.height};
  j["offset"] = {seq.offset.x, seq.offset.y};
  j["facade_depth"] = seq.facade_depth;
  j["frames"] = nlohmann::json::array();
  for (const auto& f : seq.frames) {
    nlohmann::json fj;
    fj["name"] = f.name;
    fj["H"] = geometry::toArray(f.to_mosaic);
    fj["gain"] = {f.gain[0], f.gain[1], f.gain[2]};
    j["frames"].push_back(fj);
  }
  j["occluders"] = nlohmann::json::array();
  for (const auto& o : seq.occluders)
    j["occluders"].push_back({{"kind", o.kind},
                              {"depth", o.depth},
                              {"origin", {o.origin.x, o.origin.y}},
                              {"size", {o.width_m, o.height_m}}});
  j["occlusion"] = {{"clean", seq.stats.clean},
                    {"minority", seq.stats.minority},
                    {"majority", seq.stats.majority},
                    {"unanimous", seq.stats.unanimous}};
  return j;
}

void writeSequence(const SyntheticSequence& seq, const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  fs::create_directories(dir / "frames");
  fs::create_directories(dir / "truth" / "frame_masks");
  for (const auto& f : seq.frames) {
    io::writeImage(dir / "frames" / f.name, f.image);
    io::writeImage(dir / "truth" / "frame_masks" / f.name, f.occluder_mask);
  }
  io::writeImage(dir / "truth" / "facade.png", seq.facade);
  io::writeImage(dir / "truth" / "occlusion_count.png", seq.occlusion_count);
  io::writeImage(dir / "truth" / "coverage.png", seq.coverage);
  atomicWriteFile(dir / "truth" / "homographies.json", sequenceTruthJson(seq).dump(2) + "\n");
}

}  // namespace fl::synth
