// airtree — command-line entry point: dispatches to the commands in cmd_*.cpp.
#include <cstdio>
#include <cstring>
#include <string>

#include "airtree/version.h"
#include "cli.h"

namespace {

using airtree::cli::Args;

struct Command {
  const char* name;
  int (*run)(Args&);
};

// One line per command (usage text and options: help.cpp).
const Command kCommands[] = {
    {"reconstruct", airtree::cli::cmd_reconstruct},
    {"info", airtree::cli::cmd_info},
    {"core-points", airtree::cli::cmd_core_points},
    {"wall-points", airtree::cli::cmd_wall_points},
    {"phantom", airtree::cli::cmd_phantom},
    {"render", airtree::cli::cmd_render},
    {"analyze", airtree::cli::cmd_analyze},
    {"params", airtree::cli::cmd_params},
    {"qc", airtree::cli::cmd_qc},
};

}  // namespace

namespace airtree::cli {
std::vector<std::string> command_names() {
  std::vector<std::string> names;
  for (const Command& c : kCommands) names.push_back(c.name);
  names.push_back("batch");
  names.push_back("help");
  names.push_back("version");
  return names;
}
}  // namespace airtree::cli

int main(int argc, char** argv) {
  using namespace airtree::cli;
  install_signal_cleanup();
  if (argc < 2) return usage_error("no command given");
  const std::string cmd = argv[1];
  Args args(argc, argv, 2);
  if (cmd == "help" || cmd == "--help" || cmd == "-h") {
    // `airtree help COMMAND` is `airtree COMMAND --help`.
    if (argc >= 3 && print_command_help(argv[2])) return kExitOk;
    print_usage();
    return kExitOk;
  }
  if (cmd == "version" || cmd == "--version") {
    std::printf("airtree %s\n", AIRTREE_VERSION_STRING);
    return kExitOk;
  }
  if (cmd == "batch") {  // the reconstruct options pass through unparsed (cmd_batch.cpp)
    set_command(cmd);
    if (args.wants_help() && print_command_help(cmd)) return kExitOk;
    return cmd_batch(argc - 2, argv + 2);
  }
  for (const Command& c : kCommands) {
    if (cmd != c.name) continue;
    set_command(cmd);
    if (args.wants_help() && print_command_help(cmd)) return kExitOk;
    return c.run(args);
  }
  const std::string near = closest_match(cmd, command_names());
  return usage_error("unknown command '" + cmd + "'" +
                     (near.empty() ? "" : " (did you mean '" + near + "'?)"));
}
