#pragma once
/// @file
/// Umbrella header of the local planning module: LocalPlanner (FASTER's whole / safe /
/// committed routes), its options and plan, and the recovery pieces it and the demo
/// use (the altitude band view, the unknown-space clearance, the escape route).

#include "kinojgm/local/altitude_band.hpp"
#include "kinojgm/local/escape.hpp"
#include "kinojgm/local/local_plan.hpp"
#include "kinojgm/local/local_planner.hpp"
#include "kinojgm/local/local_planner_options.hpp"
#include "kinojgm/local/unknown_clearance.hpp"
