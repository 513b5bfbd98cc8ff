#include "app/cli/bench_workloads.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "engine/aerial/map.h"
#include "engine/aerial/planner.h"
#include "engine/aerial/road_likelihood.h"
#include "engine/aerial/road_tracer.h"
#include "engine/aerial/scene.h"
#include "engine/core/error.h"
#include "engine/geometry/polygon.h"
#include "engine/grammar/parser.h"
#include "engine/lattice/lattice.h"
#include "engine/pipeline/clean_job.h"
#include "engine/pipeline/mosaic_job.h"
#include "engine/synth/aerial.h"
#include "engine/synth/facade_scene.h"
#include "engine/synth/sequence.h"

namespace fl::cli::bench {
namespace {

std::string format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[160];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

int scaled(int n, const WorkloadOptions& o) {
  return std::max(2, static_cast<int>(std::lround(n * o.scale)));
}

bool reference(const WorkloadOptions& o) { return !o.quick && o.scale == 1.0; }

struct Frames {
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
};

std::shared_ptr<const Frames> makeFrames(int frames, int width, int height, std::uint64_t seed) {
  synth::SequenceOptions so;
  so.frames = frames;
  so.width = width;
  so.height = height;
  so.seed = seed;
  so.Check();
  const synth::SyntheticSequence seq = synth::generateSequence(so);
  auto out = std::make_shared<Frames>();
  for (const auto& f : seq.frames) {
    out->images.push_back(f.image);
    out->names.push_back(f.name);
  }
  return out;
}

std::string sizeText(int frames, int width, int height) {
  char buf[80];
  std::snprintf(buf, sizeof buf, "%d frames %dx%d", frames, width, height);
  return buf;
}

Workload mosaic(const WorkloadOptions& o) {
  const int n = scaled(o.quick ? 8 : 18, o), w = o.quick ? 240 : 360, h = o.quick ? 160 : 240;
  auto frames = makeFrames(n, w, h, o.seed);
  Workload wl{"mosaic", sizeText(n, w, h), double(n) * w * h, "<= 1 s (18x360x240)",
              reference(o) ? 1000.0 : 0.0, "registration < 2 min (Pentium M 1.7 GHz)", {}};
  wl.run = [frames](const JobContext& ctx) {
    pipeline::MosaicJobOptions opt;
    opt.keep_warped = false;
    opt.Check();
    const auto r = pipeline::runMosaicJob(frames->images, frames->names, opt, ctx);
    return format("mosaic %.0fx%.0f, pair RMS %.3f px", r.mosaic_size.width, r.mosaic_size.height,
                  r.rms_refined_px);
  };
  return wl;
}

Workload clean(const WorkloadOptions& o) {
  const int n = scaled(o.quick ? 8 : 18, o), w = o.quick ? 240 : 360, h = o.quick ? 160 : 240;
  auto frames = makeFrames(n, w, h, o.seed);
  Workload wl{"clean", sizeText(n, w, h), double(n) * w * h, "<= 5 s (18x360x240)",
              reference(o) ? 5000.0 : 0.0,
              "Stage 1 82-1983 s + Stage 2 <= 10 min (Tab. 4.1)", {}};
  wl.run = [frames, seed = o.seed](const JobContext& ctx) {
    pipeline::CleanJobOptions opt;
    opt.seed = seed;
    opt.Check();
    const auto r = pipeline::runCleanJob(frames->images, frames->names, opt, ctx);
    return format("omega %.0f px, stage1 %.0f px, stage2 %.0f px", r.omega_pixels,
                  r.stage1_pixels, r.stage2_pixels);
  };
  return wl;
}

std::shared_ptr<const synth::FacadeScene> makeFacade(const WorkloadOptions& o) {
  synth::FacadeSceneOptions fo;
  fo.cols = scaled(5, o);
  fo.width = (o.quick ? 480 : 800) * fo.cols / 5;
  fo.height = o.quick ? 360 : 600;
  fo.rows = 4;
  fo.seed = o.seed;
  fo.Check();
  return std::make_shared<const synth::FacadeScene>(synth::generateFacadeScene(fo));
}

Workload lattice(const WorkloadOptions& o) {
  auto scene = makeFacade(o);
  char size[80];
  std::snprintf(size, sizeof size, "%dx%d, %zu windows", scene->image.cols, scene->image.rows,
                scene->windows.size());
  Workload wl{"lattice", size, double(scene->image.total()), "<= 1 s (800x600)",
              reference(o) ? 1000.0 : 0.0,
              "20.2 s tokens + 15.9 s graph + 1.9 s MCMC", {}};
  wl.run = [scene](const JobContext& ctx) {
    lattice::LatticeOptions opt;
    opt.Check();
    const auto r = lattice::discoverLattice(scene->image, opt, {}, ctx);
    return format("%.0f tokens, %.0f windows, mcmc %.1f ms", r.tokens, double(r.windows.size()),
                  r.timings_ms.mcmc);
  };
  return wl;
}

Workload parse(const WorkloadOptions& o) {
  auto scene = makeFacade(o);
  auto quads = std::make_shared<std::vector<std::array<cv::Point2d, 4>>>();
  for (const auto& w : scene->windows) quads->push_back(w.corners);
  char size[80];
  std::snprintf(size, sizeof size, "%dx%d, %zu windows", scene->image.cols, scene->image.rows,
                quads->size());
  Workload wl{"parse", size, double(quads->size()), "<= 0.5 s (800x600 ~20 windows)",
              reference(o) ? 500.0 : 0.0, "-", {}};
  wl.run = [scene, quads](const JobContext& ctx) {
    grammar::ParseOptions opt;
    opt.Check();
    const auto r = grammar::parseWindows(scene->image, *quads, opt, {}, ctx);
    return format("%.0f productions, %.0f/%.0f accepted", double(r.derivation.size()), r.accepted,
                  r.iterations);
  };
  return wl;
}

std::shared_ptr<const synth::AerialScene> makeAerial(const WorkloadOptions& o) {
  synth::AerialOptions ao;
  ao.width = o.quick ? 400 : 600;
  ao.height = o.quick ? 400 : 600;
  ao.seed = o.seed;
  ao.Check();
  return std::make_shared<const synth::AerialScene>(synth::generateAerial(ao));
}

Workload plan(const WorkloadOptions& o) {
  auto aerial = makeAerial(o);
  auto scene = std::make_shared<const aerial::Scene>(
      aerial::buildingsFromFeatures(synth::footprintsGeoJson(*aerial), "synthetic", 10.0));
  // The building with the longest perimeter (the 325 m building is the reference).
  int best = 0;
  double perimeter = 0.0;
  for (int i = 0; i < static_cast<int>(scene->buildings().size()); ++i) {
    const double p = geometry::perimeter(scene->buildings()[static_cast<std::size_t>(i)].footprint);
    if (p > perimeter) perimeter = p, best = i;
  }
  if (scene->buildings().empty()) throw InputError("bench plan", "the synthetic map has no buildings");
  char size[80];
  std::snprintf(size, sizeof size, "1 building, %.0f m perimeter", perimeter);
  Workload wl{"plan", size, perimeter, "<= 0.5 s (one 325 m building)",
              reference(o) ? 500.0 : 0.0, "- (no time given)", {}};
  wl.run = [scene, best](const JobContext& ctx) {
    aerial::PlanOptions opt;
    opt.Check();
    const auto r = aerial::planBuilding(*scene, best, opt, ctx);
    return format("%.0f guards, %.0f%% covered, tour %.0f m", double(r.guards.size()),
                  100.0 * r.fraction_covered, r.tour.length);
  };
  return wl;
}

Workload trace(const WorkloadOptions& o) {
  auto aerial = makeAerial(o);
  auto map = std::make_shared<aerial::AerialMap>();
  map->image = aerial->image;
  const double* w = aerial->world;
  map->transform = {w[0], w[1], w[2], w[3], w[4], w[5]};
  map->crs = aerial->crs;
  auto fixes = std::make_shared<std::vector<aerial::TrackFix>>();
  for (const auto& f : aerial->fixes) {
    if (!f.in_outage) fixes->push_back({f.t, f.measured});
  }
  const int particles = scaled(o.quick ? 300 : 1000, o);
  char size[80];
  std::snprintf(size, sizeof size, "%zu fixes, %d particles", fixes->size(), particles);
  Workload wl{"trace", size, double(particles), ">= 500 it/s with 1000 particles", 0.0,
              "1000 particles in real time (2.5x2.5 km)", {}};
  wl.run = [map, fixes, particles](const JobContext& ctx) {
    aerial::TracerOptions opt;
    opt.particles = particles;
    opt.Check();
    const auto r = aerial::traceRoad(*map, *fixes, opt, ctx);
    return format("%.0f iterations, %.0f it/s", r.iterations, r.iterationsPerSecond());
  };
  return wl;
}

// The same trace with the learned road likelihood (roads.onnx through OpenCV dnn): the net runs
// once per trace (setup), the particles read P from its raster.
Workload traceLearned(const WorkloadOptions& o) {
  Workload wl = trace(o);
  wl.name = "trace_learned";
  auto plain = wl.run;
  auto aerialScene = makeAerial(o);
  auto map = std::make_shared<aerial::AerialMap>();
  map->image = aerialScene->image;
  const double* w = aerialScene->world;
  map->transform = {w[0], w[1], w[2], w[3], w[4], w[5]};
  auto fixes = std::make_shared<std::vector<aerial::TrackFix>>();
  for (const auto& f : aerialScene->fixes)
    if (!f.in_outage) fixes->push_back({f.t, f.measured});
  const int particles = static_cast<int>(wl.units);
  wl.run = [map, fixes, particles](const JobContext& ctx) {
    aerial::TracerOptions opt;
    opt.particles = particles;
    opt.evidence = aerial::RoadEvidence::Learned;
    opt.road_model = aerial::defaultRoadModel();
    if (opt.road_model.empty()) return std::string("skipped: no roads.onnx found");
    opt.Check();
    const auto r = aerial::traceRoad(*map, *fixes, opt, ctx);
    return format("%.0f iterations, %.0f it/s, setup (net) %.0f ms", r.iterations,
                  r.iterationsPerSecond(), 1000.0 * r.seconds_setup);
  };
  return wl;
}

}  // namespace

const std::vector<std::string>& workloadNames() {
  static const std::vector<std::string> names = {"mosaic", "clean", "lattice", "parse",
                                                 "plan",   "trace", "trace_learned"};
  return names;
}

std::vector<Workload> makeWorkloads(const WorkloadOptions& options,
                                    const std::vector<std::string>& only) {
  for (const auto& n : only) {
    const auto& all = workloadNames();
    if (std::find(all.begin(), all.end(), n) == all.end())
      throw OptionError("only", "unknown workload \"" + n +
                                    "\" (mosaic, clean, lattice, parse, plan, trace, trace_learned)");
  }
  auto wanted = [&](const std::string& n) {
    return only.empty() || std::find(only.begin(), only.end(), n) != only.end();
  };
  std::vector<Workload> out;
  if (wanted("mosaic")) out.push_back(mosaic(options));
  if (wanted("clean")) out.push_back(clean(options));
  if (wanted("lattice")) out.push_back(lattice(options));
  if (wanted("parse")) out.push_back(parse(options));
  if (wanted("plan")) out.push_back(plan(options));
  if (wanted("trace")) out.push_back(trace(options));
  if (wanted("trace_learned")) out.push_back(traceLearned(options));
  return out;
}

}  // namespace fl::cli::bench
