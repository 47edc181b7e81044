// The parameter registry: one name per parameter, every one readable and settable, ranges
// enforced, and the README's table listing exactly the registry.
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string>

#include "airtree/parameters.h"

using namespace airtree;

TEST_CASE("every parameter has a unique name and round-trips through set and get") {
  std::set<std::string> names;
  REQUIRE(parameter_count() >= 20);
  for (size_t i = 0; i < parameter_count(); ++i) {
    const ParamInfo& p = *parameter_info(i);
    INFO(p.name);
    CHECK(names.insert(p.name).second);
    // The name is the struct field's own name (the last component of its path), or for the
    // self-check's fields the path with '_' (check_dark_hu); the two switches are named for
    // what they switch (equalize, self_check).
    std::string field = p.field, path = p.field;
    for (char& c : path) c = c == '.' ? '_' : c;
    const std::string name = p.name;
    if (name == "equalize")
      CHECK(field == "equalize.enabled");
    else if (name == "self_check")
      CHECK(field == "check.enabled");
    else
      CHECK((field.substr(field.rfind('.') + 1) == name ||
             (path == name && field.rfind("check.", 0) == 0)));
    CHECK(find_parameter(p.name) == &p);
    std::string dashed = p.name;
    for (char& c : dashed) c = c == '_' ? '-' : c;
    CHECK(find_parameter(dashed.c_str()) == &p);
    ReconstructParams params;
    double def = 0, got = 0;
    REQUIRE(get_parameter(params, p.name, &def).ok());
    CHECK(((def >= p.min && def <= p.max) || (p.allows_infinity && std::isinf(def))));
    const double v = p.kind == ParamKind::kBoolean ? 1 - def : p.max;
    REQUIRE(set_parameter(&params, p.name, v).ok());
    REQUIRE(get_parameter(params, p.name, &got).ok());
    if (p.kind == ParamKind::kReal && v > 1e30)
      CHECK(float(got) == float(v));  // float fields
    else
      CHECK(got == doctest::Approx(v).epsilon(1e-6));
    // Out of range: refused, unchanged.
    const double below = p.min - (p.kind == ParamKind::kReal ? std::fabs(p.min) * 0.5 + 1 : 1);
    const Status s = set_parameter(&params, p.name, below);
    CHECK(s.code == StatusCode::kInvalidArgument);
    CHECK(s.detail.rfind(std::string(p.name) + " = ", 0) == 0);
    REQUIRE(get_parameter(params, p.name, &got).ok());
    CHECK(got == doctest::Approx(v).epsilon(1e-6));
    CHECK(set_parameter(&params, p.name, std::nan("")).code == StatusCode::kInvalidArgument);
    if (p.kind != ParamKind::kReal)
      CHECK(set_parameter(&params, p.name, p.min + 0.5).code == StatusCode::kInvalidArgument);
  }
}

TEST_CASE("the paper's values of our additions are accepted and infinity only where allowed") {
  ReconstructParams params;
  for (size_t i = 0; i < parameter_count(); ++i) {
    const ParamInfo& p = *parameter_info(i);
    INFO(p.name);
    if (p.paper_value) {
      const double v = std::string(p.paper_value) == "inf" ? std::numeric_limits<double>::infinity()
                                                           : std::stod(p.paper_value);
      CHECK(set_parameter(&params, p.name, v).ok());
    }
    const Status inf = set_parameter(&params, p.name, std::numeric_limits<double>::infinity());
    CHECK(inf.ok() == p.allows_infinity);
  }
  CHECK(std::isinf(params.core.stop_above_hu));
  CHECK(params.wall.edge_window == 0);
  CHECK(params.carve.cavity_ratio == 0);
}

TEST_CASE("unknown names are refused with the name in the message") {
  ReconstructParams params;
  double v = 0;
  Status s = set_parameter(&params, "max_unclassified_merge", 5);
  CHECK(s.code == StatusCode::kInvalidArgument);
  CHECK(s.detail.find("max_unclassified_merge") != std::string::npos);
  CHECK(get_parameter(params, nullptr, &v).code == StatusCode::kInvalidArgument);
  CHECK(set_parameter(&params, nullptr, 1).code == StatusCode::kInvalidArgument);
  CHECK(find_parameter("") == nullptr);
  CHECK(parameter_info(parameter_count()) == nullptr);
}

TEST_CASE("the README's parameter table lists exactly the registry, with each CLI flag") {
  std::ifstream in(std::string(AIRTREE_FUZZ_DIR) + "/../README.md");
  REQUIRE(in.good());
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string readme = ss.str();
  const size_t begin = readme.find("\n## Parameters\n");
  REQUIRE(begin != std::string::npos);
  const std::string doc = readme.substr(begin, readme.find("\n## ", begin + 1) - begin);
  size_t rows = 0;
  for (size_t pos = doc.find("\n| `"); pos != std::string::npos; pos = doc.find("\n| `", pos + 1))
    ++rows;
  CHECK(rows == parameter_count());
  for (size_t i = 0; i < parameter_count(); ++i) {
    const ParamInfo& p = *parameter_info(i);
    std::string flag = std::string("--") + p.name;
    for (char& c : flag) c = c == '_' ? '-' : c;
    INFO(p.name);
    CHECK(doc.find(std::string("| `") + p.name + "` | `" + flag) != std::string::npos);
  }
}
