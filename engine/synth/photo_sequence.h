#pragma once
// The synthetic walk of engine/synth/sequence.h with a real facade photo as the wall: the
// photo (a rectified facade, e.g. the CMP base set) is the texture of the facade plane,
// scaled so that its height spans what the frames see and mirrored sideways where the walk
// sees more than its width. The occluders stand at their true depths as in generateSequence;
// with dense_trees every occluder is a tree at 5-12 m, every other one a bare trunk with
// forked branches and a sparse crown (bark and twigs next to brick, the facade visible
// through the gaps), spread so that trees cover most of the view in most frames.
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/synth/sequence.h"

namespace fl::synth {

struct PhotoSequenceOptions {
  SequenceOptions sequence;  // frames, size, occluder count, gains, noise, seed (rows unused)
  bool dense_trees = false;
  void Check() const;
};

// photo: CV_8UC3, at least 64x64. Deterministic for the options' seed. Throws InputError for
// an unusable photo.
SyntheticSequence generatePhotoSequence(const cv::Mat& photo, const PhotoSequenceOptions& options,
                                        const JobContext& ctx = JobContext());

}  // namespace fl::synth
