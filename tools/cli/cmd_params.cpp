// airtree params: every method parameter under its one name (parameters.h), with its CLI flag,
// default, accepted range and the value that restores the paper for our additions.
#include <cmath>
#include <cstdio>
#include <string>

#include "airtree/parameters.h"
#include "cli.h"

namespace airtree::cli {
namespace {

std::string number(double v) {
  if (std::isinf(v)) return "inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string flag_of(const ParamInfo& p) {
  std::string flag = std::string("--") + p.name;
  for (char& c : flag) c = c == '_' ? '-' : c;
  return flag;
}

}  // namespace

int cmd_params(Args& a) {
  const bool markdown = a.flag("--markdown");
  std::vector<std::string> rest;
  std::string err;
  if (!a.positionals(&rest, &err)) return usage_error(err);
  if (!rest.empty()) return usage_error("params takes no INPUT");
  const ReconstructParams defaults;
  if (markdown)
    std::printf(
        "| name (report key) | CLI | field | default | range | unit | paper | what |\n"
        "|---|---|---|---:|---|---|---|---|\n");
  for (size_t i = 0; i < parameter_count(); ++i) {
    const ParamInfo& p = *parameter_info(i);
    double v = 0;
    get_parameter(defaults, p.name, &v);
    const std::string range =
        p.kind == ParamKind::kBoolean
            ? "0, 1"
            : number(p.min) + " .. " + number(p.max) + (p.allows_infinity ? ", inf" : "");
    if (markdown) {  // a boolean's flag takes 0 or 1 (or --no-NAME): the range column says so
      std::printf("| `%s` | `%s` | `%s` | %s | %s | %s | %s | %s |\n", p.name, flag_of(p).c_str(),
                  p.field, number(v).c_str(), range.c_str(), p.unit,
                  p.paper_value ? p.paper_value : "", p.help);
    } else {
      const std::string flag = flag_of(p) + (p.kind == ParamKind::kBoolean ? " 0|1" : "");
      std::printf("%-28s %-10s default %-8s [%s]%s%s\n    %s\n", flag.c_str(), p.unit,
                  number(v).c_str(), range.c_str(), p.paper_value ? "  paper: " : "",
                  p.paper_value ? p.paper_value : "", p.help);
    }
  }
  return kExitOk;
}

}  // namespace airtree::cli
