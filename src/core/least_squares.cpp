#include "core/least_squares.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Dense>
#include <cmath>
#include <numeric>
#include <utility>

namespace boram {
namespace {

ceres::Solver::Options solver_options(const SolverSettings& s) {
  ceres::Solver::Options o;
  o.linear_solver_type = ceres::DENSE_QR;
  if (s.linear == SolverSettings::Linear::kSparse) {
    o.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  } else if (s.linear == SolverSettings::Linear::kSparseIfAvailable &&
             ceres::IsSparseLinearAlgebraLibraryTypeAvailable(
                 o.sparse_linear_algebra_library_type)) {
    o.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  }
  o.max_num_iterations = s.max_iterations;
  o.function_tolerance = s.function_tolerance;
  o.gradient_tolerance = s.gradient_tolerance;
  o.parameter_tolerance = s.parameter_tolerance;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  o.num_threads = 1;
  return o;
}

}  // namespace

SolveSummary solve_least_squares(ceres::Problem& problem, const SolverSettings& settings) {
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options(settings), &problem, &summary);
  SolveSummary out;
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.usable = summary.IsSolutionUsable();
  out.out_of_iterations = summary.termination_type == ceres::NO_CONVERGENCE;
  out.iterations = static_cast<int>(summary.iterations.size());
  out.final_cost = summary.final_cost;
  out.time_s = summary.total_time_in_seconds;
  out.termination = ceres::TerminationTypeToString(summary.termination_type);
  out.message = summary.message;
  return out;
}

std::string not_converged_message(const SolveSummary& summary, const std::string& what) {
  return fmt::format("{} did not converge ({} after {} iterations): {}", what, summary.termination,
                     summary.iterations, summary.message);
}

double residual_variance(double final_cost, double observations, double parameters) {
  return 2 * final_cost / std::max(observations - parameters, 1.0);
}

std::optional<Eigen::MatrixXd> parameter_covariance(ceres::Problem& problem,
                                                    const std::vector<double*>& blocks,
                                                    const std::vector<int>& sizes, double scale) {
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.num_threads = 1;
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    for (std::size_t j = i; j < blocks.size(); ++j) pairs.emplace_back(blocks[i], blocks[j]);
  }
  if (!cov.Compute(pairs, &problem)) return std::nullopt;
  const int n = std::accumulate(sizes.begin(), sizes.end(), 0);
  Eigen::MatrixXd C(n, n);
  int oi = 0;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    int oj = oi;
    for (std::size_t j = i; j < blocks.size(); ++j) {
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> B(sizes[i], sizes[j]);
      if (!cov.GetCovarianceBlock(blocks[i], blocks[j], B.data())) return std::nullopt;
      C.block(oi, oj, sizes[i], sizes[j]) = B;
      if (j != i) C.block(oj, oi, sizes[j], sizes[i]) = B.transpose();
      oj += sizes[j];
    }
    oi += sizes[i];
  }
  if (scale != 1.0) C *= scale;
  return C;
}

Linearisation linearise(ceres::Problem& problem, const std::vector<double*>& blocks) {
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = blocks;
  ceres::CRSMatrix jac;
  Linearisation out;
  double total = 0;
  out.finite = problem.Evaluate(eo, &total, &out.residuals, nullptr, &jac) && std::isfinite(total);
  for (double v : jac.values) out.finite = out.finite && std::isfinite(v);
  if (!out.finite) return out;
  const auto m = static_cast<Eigen::Index>(jac.num_cols);
  out.jtj = Eigen::MatrixXd::Zero(m, m);
  for (int r = 0; r < jac.num_rows; ++r) {
    for (int p = jac.rows[r]; p < jac.rows[r + 1]; ++p) {
      for (int q = jac.rows[r]; q < jac.rows[r + 1]; ++q) {
        out.jtj(jac.cols[p], jac.cols[q]) += jac.values[p] * jac.values[q];
      }
    }
  }
  return out;
}

std::optional<Eigen::MatrixXd> pseudo_inverse(const Eigen::MatrixXd& psd) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(psd);
  const double hi = eig.eigenvalues().maxCoeff();
  if (!(hi > 0)) return std::nullopt;
  Eigen::VectorXd inv = eig.eigenvalues();
  for (Eigen::Index i = 0; i < inv.size(); ++i) inv(i) = inv(i) > 1e-14 * hi ? 1 / inv(i) : 0;
  return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
}

}  // namespace boram
