// The airtree command-line tool: the only place in the project that prints or exits.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "airtree/progress.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree::cli {

// Exit codes (documented in the README).
enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,  // an output could not be written, cancelled, or an internal error
  kExitUsage = 2,
  kExitBadInput = 3,  // unreadable or invalid input
  kExitNoAirway = 4,
  kExitLimit = 5,  // a memory or size limit was reached
};

int exit_code_for(const Status& s);
// Prints "airtree: DETAIL" on stderr and returns the exit code for s.
int fail(const Status& s);
// For failures writing an output: prints the detail and returns kExitFailure (exit code 3 is for
// the input only).
int fail_output(const Status& s);
// Prints the one line "airtree: MESSAGE (run 'airtree help' for usage)" on stderr and returns
// kExitUsage.
int usage_error(const std::string& message);
// A message made safe for a terminal: control characters, C1 controls and bytes that are not
// valid UTF-8 are written as \xNN (valid UTF-8 text such as a file name stays readable).
std::string printable(const std::string& s);

// SIGINT, SIGTERM and SIGHUP: remove the live temporary files and the outputs this run has
// already committed (both async-signal-safe), then _exit(128 + signal): 130, 143, 129.
void install_signal_cleanup();

// Outputs that must not be the same file as each other or as an input (ISSUE 16 item 6): each
// entry is (what, path), e.g. ("-o", "m.ply"). Existing files are compared by device and inode,
// files not yet created by their resolved path (real path of the folder + name). A directory
// input (a DICOM series) stands for every regular file in it. Returns "" when all are distinct,
// else the one-line reason.
using NamedPath = std::pair<std::string, std::string>;
std::string output_collision(const std::vector<NamedPath>& inputs,
                             const std::vector<NamedPath>& outputs);

// Files written by a command, removed together when a later output fails or on a signal, so
// that no partial result is left.
class OutputSet {
 public:
  OutputSet() = default;
  ~OutputSet();  // forgets the signal-cleanup registrations (the files stay)
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;
  void add(const std::string& path);
  uint64_t count() const { return paths_.size(); }
  void discard();

 private:
  std::vector<std::string> paths_;
  std::vector<int> handles_;
};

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

// --allow-external-data, --memory-mb for the readers (the inflated copy of a compressed input is
// bounded by --memory-mb too). Returns false with *error set on a bad value.
struct InputOptions {
  bool allow_external_data = false;
  uint64_t memory_limit_bytes = 0;  // 0 = no --memory-mb
};
bool parse_input_options(Args& a, InputOptions* o, std::string* error);
int cmd_info(Args& args);
int cmd_core_points(Args& args);
int cmd_wall_points(Args& args);
int cmd_reconstruct(Args& args);
int cmd_phantom(Args& args);
int cmd_render(Args& args);
int cmd_params(Args& args);
int cmd_analyze(Args& args);
// The report's identity of the input (docs/report.md): a file's size with its detached data
// file, or a folder's regular files; the DICOM Series Instance UID of the series read.
struct InputIdentity {
  std::string kind;  // "file" or "folder"
  uint64_t size_bytes = 0;
  uint64_t file_count = 0;
  bool has_series_uid = false;
  std::string series_uid;
};
InputIdentity input_identity(const std::string& path, const io::VolumeFile& file,
                             const io::ReadOptions& options);
// Now as ISO 8601 UTC, e.g. "2026-12-16T15:38:02Z".
std::string utc_timestamp();
// Reads a mesh file by its extension (.stl, .obj, .vtk, .vtp; PLY otherwise).
Status read_any_mesh(const std::string& path, TriMesh* mesh);
// The tree of a mesh file (world LPS mm) on an analysis grid of grid_mm (0 = automatic).
Status tree_of_mesh_file(const std::string& path, double grid_mm, const TreeParams& params,
                         AirwayTree* tree);
// Runs reconstruct() with the tree stage on the volume named by the remaining arguments (the
// engine options of `reconstruct` apply); -1 on success, else the exit code (error printed).
int reconstruct_for_tree(Args& args, bool quiet, const TreeParams& tree, ReconstructResult* result,
                         VolumeGeometry* geometry);

}  // namespace airtree::cli
