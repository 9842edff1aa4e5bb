#include "cli/json_out.hpp"

#include <cstdio>

namespace boram::cli {

void print_json(const nlohmann::json& j) {
  std::string text = j.dump();
  std::fwrite(text.data(), 1, text.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

}  // namespace boram::cli
