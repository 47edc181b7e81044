// airtree — every tunable of ReconstructParams under one name, for the CLI, the report, the C API
// and the README's table.
//
// A parameter's name is the name of its struct field (fields are unique across the stage structs);
// the CLI flag is "--" + the name with '-' for '_' (a boolean is "--name 0|1" or "--no-name"), and
// the report writes it under the same name. Thread count, seed and memory limit are not method
// parameters: they belong to Execution (execution.h).
#pragma once

#include <cstddef>

#include "airtree/pipeline.h"
#include "airtree/status.h"

namespace airtree {

enum class ParamKind : unsigned char { kInteger, kReal, kBoolean };

struct ParamInfo {
  const char* name;   // e.g. "ray_length_factor"
  const char* field;  // the struct path in ReconstructParams, e.g. "wall.ray_length_factor"
  const char* stage;  // stage_name() of the stage it tunes, e.g. "wall_points"
  ParamKind kind;
  double min, max;       // accepted values: min <= v <= max (integers: whole numbers)
  bool allows_infinity;  // +inf also accepted (stop_above_hu: the paper's full sweep)
  const char* unit;      // "HU", "mm", "mm2", "spacings", "" ...
  // The value that restores the paper's rule for one of our additions; nullptr for the paper's
  // own parameters.
  const char* paper_value;
  const char* help;  // one line
};

// The parameters, in pipeline order. Never null for index < parameter_count().
size_t parameter_count() noexcept;
const ParamInfo* parameter_info(size_t index) noexcept;
// By name ('_' or '-' both accepted); nullptr when there is no such parameter.
const ParamInfo* find_parameter(const char* name) noexcept;

// Reads or sets one parameter. set_parameter checks kind and range (booleans: 0 or 1) and returns
// kInvalidArgument with a one-line detail ("rays = 0: expected an integer in [1, 100000]") or for
// an unknown name; params is unchanged then. get_parameter returns kInvalidArgument for an
// unknown name. Both are safe with any name string (null included).
Status set_parameter(ReconstructParams* params, const char* name, double value);
Status get_parameter(const ReconstructParams& params, const char* name, double* value);

}  // namespace airtree
