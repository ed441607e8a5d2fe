#pragma once
/// @file
/// Umbrella header of the sim module (the true plant and its environment).

#include "kinojgm/sim/flight_runner.hpp"
#include "kinojgm/sim/imu.hpp"
#include "kinojgm/sim/odometry.hpp"
#include "kinojgm/sim/plant.hpp"
#include "kinojgm/sim/wind.hpp"
