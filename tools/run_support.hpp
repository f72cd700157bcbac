#pragma once
// Shared pieces of the run/demo sub-commands: estimator options from YAML and the dataset
// driver.
#include <string>

#include "estimator/options.hpp"
#include "estimator/pipeline.hpp"

namespace trail::tools {

/// Applies `estimator:` keys (field names of estimator::Options) of a YAML file onto *o.
/// Unknown keys are an error (typos must not pass silently).
bool load_options_yaml(const std::string& path, estimator::Options* o, std::string* error);

/// Runs one estimator over a dataset directory. Ground truth (if any) gives metrics.
bool run_dataset(const std::string& dir, const estimator::Options& o, bool profile,
                 bool progress, estimator::RunRecord* run, std::string* error);

}  // namespace trail::tools
