#pragma once
// Foreground occluders for the synthetic facade scenes: textured RGBA sprites (trees, lamp
// poles, cars, vans, signs) that stand on their own planes between the camera and the facade, so
// that their parallax against the facade is geometrically right (thesis §4.1.2: foreground
// moves against the stabilised building).
#include <cstdint>
#include <string>

#include "engine/synth/render.h"

namespace fl::synth {

enum class OccluderKind { Tree, Pole, Car, Van, Sign };

std::string toString(OccluderKind kind);

struct OccluderSprite {
  OccluderKind kind = OccluderKind::Tree;
  Sprite sprite;                 // premultiplied colour + alpha, pixels_per_metre texels/metre
  double pixels_per_metre = 0.0;
  double width_m = 0.0;
  double height_m = 0.0;
  // Anchor: the sprite's bottom centre stands on the ground (trees, poles, cars); signs hang
  // at a height chosen by the scene.
};

// A textured sprite of the given kind; the size in metres is randomised within realistic
// bounds. Deterministic for `seed`.
OccluderSprite makeOccluder(OccluderKind kind, double pixels_per_metre, std::uint64_t seed);

// A tree (kind Tree) with a tall bare trunk, forked branches down to twigs and a sparse crown
// of small leaf clusters: brown bark next to the wall, the wall visible through its gaps.
OccluderSprite makeBranchyTree(double pixels_per_metre, std::uint64_t seed);

}  // namespace fl::synth
