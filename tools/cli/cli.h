// The airtree command-line tool: the only place in the project that prints or exits.
#pragma once

#include <cstdint>
#include <functional>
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
// Prints the one line "airtree: MESSAGE (run 'airtree COMMAND --help' for usage)" on stderr
// (COMMAND as set by set_command, else "airtree help") and returns kExitUsage.
int usage_error(const std::string& message);
// The command being run, for usage_error's pointer to its --help.
void set_command(const std::string& name);
const std::string& current_command();
// The candidate closest to word by edit distance (insertions, deletions, substitutions and
// transpositions of neighbours), or "" when none is close enough to be a likely misspelling.
std::string closest_match(const std::string& word, const std::vector<std::string>& candidates);

// Output paths are checked before any work (ISSUE 15): the extension must be one of `extensions`
// (case-insensitive, e.g. {".ply", ".stl", ".obj"}; empty = any), the path must not be a folder,
// and its folder must exist and be writable. Returns -1 when fine, else prints one line naming
// the option and returns the exit code (2 for a wrong extension, 1 for a folder problem).
int check_output_path(const std::string& option, const std::string& path,
                      const std::vector<std::string>& extensions);
// The same for a folder that the command creates (--dump DIR): DIR must be a writable folder, or
// its nearest existing parent must be.
int check_output_dir(const std::string& option, const std::string& dir);
// True when path ends in ext, ignoring case.
bool has_extension(const std::string& path, const std::string& ext);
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
  // A boolean option: "--name VALUE" when a number follows (0 or 1; others are refused by the
  // caller's range check), "--name=VALUE", or "--name" alone (= "1", the spelling 3D Slicer
  // passes for a checked box); false when absent.
  bool take_bool(const std::string& name, std::string* value);
  bool flag(const std::string& name);
  // The remaining arguments must be exactly the positional ones (no leftover --options).
  // An unknown option is reported with the closest option this command asked for
  // ("unknown option --rayss (did you mean '--rays'?)").
  bool positionals(std::vector<std::string>* out, std::string* error);
  const std::string& error() const { return error_; }
  // True when --help or -h is among the arguments.
  bool wants_help() const;
  // Every option name asked for so far (take, flag), for "did you mean".
  const std::vector<std::string>& known() const { return known_; }

 private:
  void learn(const std::string& name);
  std::vector<std::string> args_;
  std::vector<bool> used_;
  std::vector<std::string> known_;
  std::string error_;
};

// `airtree COMMAND --help`: the command's usage and options on stdout; false for a command
// without help text.
bool print_command_help(const std::string& command);
// The usage line(s) of every command, for `airtree help`.
void print_usage();
// The names of the commands, for "did you mean".
std::vector<std::string> command_names();

bool parse_int(const std::string& s, int64_t lo, int64_t hi, int64_t* out);
bool parse_double(const std::string& s, double* out);
bool parse_triple(const std::string& s, double out[3]);

// Progress on stderr, silenced by --quiet. On a terminal: a live line "[N/M] stage [bar] P %
// elapsed" redrawn as the engine reports (at most ~20 times a second), replaced by the stage's
// summary when it ends. Otherwise (a log file, a pipe): one line per stage when it ends, no
// carriage returns. Stages are numbered in the order of `plan` (set_plan).
class ProgressDisplay {
 public:
  explicit ProgressDisplay(bool quiet);
  ~ProgressDisplay();
  ProgressDisplay(const ProgressDisplay&) = delete;
  ProgressDisplay& operator=(const ProgressDisplay&) = delete;
  // The stages this run goes through, in order (for "stage N of M").
  void set_plan(const std::vector<Stage>& plan);
  // The stage records reconstruct() fills in (ReconstructResult::stages): a stage's summary line
  // is printed from its record as soon as the next stage reports (records are written when a
  // stage ends).
  void watch(const StageRecord* records) { records_ = records; }
  Progress progress();
  // Prints the summary line of stage unless it was printed already.
  void stage_done(Stage stage, double seconds, const std::string& note);
  // Prints the summary lines of the watched stages not yet printed (after reconstruct()).
  void finish_watched();
  void message(const std::string& line);
  bool quiet() const { return quiet_; }
  // 3D Slicer's progress protocol on stdout (reconstruct --slicer-progress, passed by the module
  // XML): <filter-start>, then <filter-progress> (the whole run, 0..1) and
  // <filter-stage-progress> (the stage) as the engine reports, <filter-comment> per stage, and
  // <filter-end> from the destructor. Independent of --quiet.
  void slicer_protocol(bool on);

 private:
  static bool callback(void* user, Stage stage, uint64_t done, uint64_t total);
  void clear_bar();
  std::string prefix(Stage stage) const;
  void summary(Stage stage);
  bool quiet_;
  bool tty_;
  double start_;
  std::vector<Stage> plan_;
  const StageRecord* records_ = nullptr;
  bool printed_[int(Stage::kCount_)] = {};
  int last_stage_ = -1;
  int last_percent_ = -1;
  double last_draw_ = 0;
  bool bar_open_ = false;
  bool slicer_ = false;
  int slicer_stage_ = -1;
  int slicer_permille_ = -1;
};

// The stages reconstruct() runs for these parameters, from kRead to kOutput.
std::vector<Stage> planned_stages(const ReconstructParams& params);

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
// `airtree reconstruct --xml`: the 3D Slicer CLI-module description (SlicerExecutionModel).
int print_slicer_xml();
int cmd_qc(Args& args);
// argv: the arguments after "batch" (the reconstruct options pass through unparsed).
int cmd_batch(int argc, char** argv);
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
class JsonWriter;
// The fields "slice_spacing_mm" (the largest spacing, as the self-check uses it) and
// "slice_thickness_mm" (DICOM Slice Thickness; null when the file states none), shared by the
// report's input object and `info --json`.
void slice_fields_json(JsonWriter& w, const io::VolumeFile& file);
// Reads a mesh file by its extension (.stl, .obj, .vtk, .vtp; PLY otherwise).
Status read_any_mesh(const std::string& path, TriMesh* mesh);
// The tree of a mesh file (world LPS mm) on an analysis grid of grid_mm (0 = automatic).
Status tree_of_mesh_file(const std::string& path, double grid_mm, const TreeParams& params,
                         AirwayTree* tree);
// Takes the method parameters of the registry (parameters.h) given as --name VALUE (booleans
// also --no-name) into *params: all of them, or only those of one stage ("tree"). false with a
// one-line *err for a bad value.
bool take_method_params(Args& args, const char* stage, ReconstructParams* params, std::string* err);
// Runs reconstruct() with the tree stage on the volume named by the remaining arguments (the
// engine options of `reconstruct` apply); -1 on success, else the exit code (error printed).
// A missing INPUT is named as such.
// `outputs` are the command's output paths (refused when one is the input); check_outputs runs
// once the command line is parsed, before the input is opened (-1: go on, else the exit code).
int reconstruct_for_tree(Args& args, bool quiet, const TreeParams& tree, ReconstructResult* result,
                         VolumeGeometry* geometry, const std::vector<NamedPath>& outputs,
                         const std::function<int()>& check_outputs);

}  // namespace airtree::cli
