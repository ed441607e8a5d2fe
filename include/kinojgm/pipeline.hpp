#pragma once
/// @file
/// Umbrella header of the pipeline module: PipelineOptions and its presets.

#include "kinojgm/pipeline/pipeline_options.hpp"
