#pragma once
/// @file
/// Umbrella header: all of kinojgm.

#include "kinojgm/core.hpp"
#include "kinojgm/corridor.hpp"
#include "kinojgm/estimation.hpp"
#include "kinojgm/gp.hpp"
#include "kinojgm/io.hpp"
#include "kinojgm/local.hpp"
#include "kinojgm/map.hpp"
#include "kinojgm/model.hpp"
#include "kinojgm/mpc.hpp"
#include "kinojgm/pipeline.hpp"
#include "kinojgm/search.hpp"
#include "kinojgm/sim.hpp"
#include "kinojgm/world.hpp"
