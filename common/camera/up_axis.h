// The world's up direction from a set of photos of an object, for what must show it upright
// (the glTF export, the capture coverage's elevations) when the model's frame is SfM's, which
// fixes no up.
//
// Hand-held shots have little roll, so one image axis of each photo is horizontal: its x axis
// when it is stored upright, its y axis when a portrait shot is stored sideways (rodin-a's are,
// with no Orientation tag). Up is the direction most nearly perpendicular to one axis of every
// photo: the best of ~2000 directions of a hemisphere, refined as the direction most nearly
// perpendicular to the axes it picked. (The photos' mean "up" leans towards the object by their
// downward tilts, which differ around a walk.) The sign comes from the upright photos' own "up"
// (image rows run down), or, when every photo is sideways, from the cameras being above the
// object on average. Shots along a narrow arc have near parallel axes, which fix no up: there the
// photos' mean "up" is taken. Roll of 5 degrees rms tilts the result by up to ~4 degrees.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "common/camera/camera.h"

namespace svbrdf::common {

// Unit up vector in the photos' world frame; `centre` is the object's (for the sign when every
// photo is sideways). `images` must not be empty.
Eigen::Vector3d PhotosUp(const std::vector<const Image*>& images, const Eigen::Vector3d& centre);

}  // namespace svbrdf::common
