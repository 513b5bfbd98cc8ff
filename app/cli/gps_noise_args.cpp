#include "app/cli/gps_noise_args.h"

#include "engine/core/error.h"

namespace fl::cli {

void addGpsNoiseOptions(CLI::App* cmd, GpsNoiseArgs& a) {
  cmd->add_option("--gps-model", a.model,
                  "GPS error: measured (the Chicago traces' sigma, correlation time, outliers, "
                  "outages; see eval gps) or ar1 (AR(1) rho 0.6 per 1 Hz fix)")
      ->check(CLI::IsMember({"measured", "ar1"}))
      ->capture_default_str();
  cmd->add_option("--gps-sigma", a.sigma,
                  "GPS error std per axis, m (default: the model's; ar1 " +
                      std::to_string(static_cast<int>(a.ar1_sigma)) + " m)");
  cmd->add_option("--correlation-time", a.correlation_time,
                  "Measured model: one slow error component of this correlation time, s");
}

synth::GpsNoiseOptions gpsNoiseFromArgs(const GpsNoiseArgs& a) {
  synth::GpsNoiseOptions noise;
  if (a.model == "measured") {
    noise = synth::GpsNoiseOptions::measured();
  } else {
    noise.sigma_m = a.ar1_sigma;
  }
  if (a.sigma >= 0) noise.sigma_m = a.sigma;
  if (a.correlation_time >= 0) {
    if (noise.model == synth::GpsNoiseModel::Ar1)
      throw OptionError("correlation-time", "--correlation-time needs --gps-model measured");
    // One slow component of this correlation time (a simpler error than the measured one).
    noise.fast_fraction = 0.0;
    noise.slow_time_s = a.correlation_time;
  }
  noise.Check();
  return noise;
}

}  // namespace fl::cli
