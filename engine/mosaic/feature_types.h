#pragma once
// The feature detector names the registration accepts (parseFeatureType in registration.h):
// what the editor's and the CLI's choices list, so that neither offers a detector the engine
// refuses. Its own header so that a list of names does not rebuild every user of
// registration.h.
#include <string>
#include <vector>

namespace fl::mosaic {

// Every name parseFeatureType accepts, in FeatureType order.
std::vector<std::string> featureTypeNames();

}  // namespace fl::mosaic
