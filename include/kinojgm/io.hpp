#pragma once
/// @file
/// Umbrella header of the io module (file formats and plots; never included by the
/// numerical modules).

#include "kinojgm/io/flight_html.hpp"
#include "kinojgm/io/flight_json.hpp"
#include "kinojgm/io/flight_record.hpp"
#include "kinojgm/io/flight_svg.hpp"
#include "kinojgm/io/polytope_mesh.hpp"
#include "kinojgm/io/svg.hpp"
