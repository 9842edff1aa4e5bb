// JSON output helpers shared by the subcommands: Eigen objects as nested
// arrays, and exactly one object on stdout.
#pragma once

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

namespace boram::cli {

inline nlohmann::json matrix_json(const Eigen::MatrixXd& M) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < M.cols(); ++j) row.push_back(M(i, j));
    out.push_back(row);
  }
  return out;
}

inline nlohmann::json vector_json(const Eigen::VectorXd& v) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(v(i));
  return out;
}

// Prints `j` and a newline on stdout. Non-finite numbers become null.
void print_json(const nlohmann::json& j);

}  // namespace boram::cli
