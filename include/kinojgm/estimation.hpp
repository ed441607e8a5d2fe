#pragma once
/// @file
/// Umbrella header of the estimation module: the state and external-force
/// estimator (the paper's VID-Fusion role) and its inputs.

#include "kinojgm/estimation/external_force_estimator.hpp"
#include "kinojgm/estimation/external_force_estimator_options.hpp"
#include "kinojgm/estimation/odometry_measurement.hpp"
