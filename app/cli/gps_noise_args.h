#pragma once
// The GPS error options `synth aerial` and `eval trace` share: one set of flags, one meaning.
//   --gps-model measured|ar1   the Chicago-measured model (eval gps) or the AR(1) ρ 0.6 one
//   --gps-sigma S              the model's stationary sigma per axis, metres
//   --correlation-time T       measured only: one slow component of this correlation time
#include <string>

#include <CLI/CLI.hpp>

#include "engine/synth/gps_noise.h"

namespace fl::cli {

struct GpsNoiseArgs {
  std::string model;             // "measured" | "ar1"
  double sigma = -1.0;           // < 0: the model's (ar1: `ar1_sigma`)
  double correlation_time = -1.0;  // < 0: the model's
  double ar1_sigma = 8.0;        // the ar1 model's sigma when --gps-sigma is not given
};

// Adds the three flags to `cmd`; `a.model` holds the default model.
void addGpsNoiseOptions(CLI::App* cmd, GpsNoiseArgs& a);

// The noise model the flags describe, checked (OptionError: "--correlation-time needs
// --gps-model measured").
synth::GpsNoiseOptions gpsNoiseFromArgs(const GpsNoiseArgs& a);

}  // namespace fl::cli
