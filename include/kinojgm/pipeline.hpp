#pragma once
/// @file
/// Umbrella header of the pipeline module: the Pipeline facade, PipelineOptions and
/// its presets.

#include "kinojgm/pipeline/pipeline.hpp"
#include "kinojgm/pipeline/pipeline_options.hpp"
