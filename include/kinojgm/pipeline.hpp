#pragma once
/// @file
/// Umbrella header of the pipeline module: the Pipeline facade, PipelineOptions, its
/// presets and its YAML files.

#include "kinojgm/pipeline/pipeline.hpp"
#include "kinojgm/pipeline/pipeline_options.hpp"
#include "kinojgm/pipeline/pipeline_yaml.hpp"
