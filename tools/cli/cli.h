// The airtree command-line tool: the only place in the project that prints or exits.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "airtree/pipeline.h"
#include "airtree/progress.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree::cli {

// Exit codes (documented in the README).
enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,     // an output could not be written, cancelled, or an internal error
  kExitUsage = 2,
  kExitBadInput = 3,    // unreadable or invalid input
  kExitNoAirway = 4,
  kExitLimit = 5,       // a memory or size limit was reached
};

int exit_code_for(const Status& s);
// Prints "airtree: DETAIL" on stderr and returns the exit code for s.
int fail(const Status& s);
// For failures writing an output: prints the detail and returns kExitFailure (exit code 3 is for
// the input only).
int fail_output(const Status& s);
// Prints "airtree: MESSAGE" plus a hint on stderr and returns kExitUsage.
int usage_error(const std::string& message);

// Command-line arguments after the command name, consumed as they are recognised.
class Args {
 public:
  Args(int argc, char** argv, int first);
  // Takes "--name VALUE" (or "--name=VALUE"); false when absent. *error set on a missing value.
  bool take(const std::string& name, std::string* value);
  std::vector<std::string> take_all(const std::string& name);
  bool flag(const std::string& name);
  // The remaining arguments must be exactly the positional ones (no leftover --options).
  bool positionals(std::vector<std::string>* out, std::string* error);
  const std::string& error() const { return error_; }

 private:
  std::vector<std::string> args_;
  std::vector<bool> used_;
  std::string error_;
};

bool parse_int(const std::string& s, int64_t lo, int64_t hi, int64_t* out);
bool parse_double(const std::string& s, double* out);
bool parse_triple(const std::string& s, double out[3]);

// Progress on stderr: a live bar when stderr is a terminal, plain lines otherwise.
class ProgressDisplay {
 public:
  explicit ProgressDisplay(bool quiet);
  ~ProgressDisplay();
  Progress progress();
  void stage_done(Stage stage, double seconds, const std::string& note);
  void message(const std::string& line);

 private:
  static bool callback(void* user, Stage stage, uint64_t done, uint64_t total);
  bool quiet_;
  bool tty_;
  int last_stage_ = -1;
  int last_percent_ = -1;
  bool bar_open_ = false;
};

// Peak resident memory of this process so far, in bytes.
uint64_t peak_rss_bytes();
double now_seconds();

int cmd_info(Args& args);
int cmd_core_points(Args& args);
int cmd_wall_points(Args& args);
int cmd_reconstruct(Args& args);
int cmd_phantom(Args& args);
int cmd_render(Args& args);
int cmd_analyze(Args& args);
// The tree of a mesh file (world LPS mm) on an analysis grid of grid_mm (0 = automatic).
Status tree_of_mesh_file(const std::string& path, double grid_mm, const TreeParams& params, AirwayTree* tree);
// Runs reconstruct() with the tree stage on the volume named by the remaining arguments (the
// engine options of `reconstruct` apply); -1 on success, else the exit code (error printed).
int reconstruct_for_tree(Args& args, bool quiet, const TreeParams& tree, ReconstructResult* result,
                         VolumeGeometry* geometry);

}  // namespace airtree::cli
