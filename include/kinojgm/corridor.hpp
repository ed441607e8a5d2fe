#pragma once
/// @file
/// Umbrella header of the corridor module: Polytope, Corridor, CorridorOptions and
/// the CorridorDecomposer that builds obstacle-free convex polytopes along a route.

#include "kinojgm/corridor/corridor.hpp"
#include "kinojgm/corridor/corridor_decomposer.hpp"
#include "kinojgm/corridor/corridor_options.hpp"
#include "kinojgm/corridor/polytope.hpp"
