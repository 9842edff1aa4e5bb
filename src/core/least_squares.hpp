// What every Ceres fit in core shares: the solver's settings for a small
// problem, running it and reading its convergence, and the covariance of the
// fitted parameters. Only the translation units that build a ceres::Problem
// include this header (they include <ceres/ceres.h> themselves); it names
// ceres::Problem by a forward declaration only, so that it stays cheap.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace ceres {
class Problem;
}

namespace boram {

// The solver's settings. The defaults are the fits' usual ones: dense QR
// (a few parameters, or a few hundred residuals per parameter), tight
// tolerances, one thread, silent.
struct SolverSettings {
  int max_iterations = 200;
  double function_tolerance = 1e-12;
  double gradient_tolerance = 1e-14;
  double parameter_tolerance = 1e-12;
  // kSparse: sparse normal Cholesky (many small parameter blocks);
  // kSparseIfAvailable: that when Ceres was built with a sparse library,
  // else dense QR.
  enum class Linear { kDenseQr, kSparse, kSparseIfAvailable };
  Linear linear = Linear::kDenseQr;
};

// What a solve ended with.
struct SolveSummary {
  bool converged = false;          // Ceres's CONVERGENCE (its solution is then usable)
  bool usable = false;             // Ceres's IsSolutionUsable()
  bool out_of_iterations = false;  // Ceres's NO_CONVERGENCE: the iteration or time limit
  int iterations = 0;              // Ceres's count: the starting point is iteration 0
  double final_cost = 0;           // half the sum of squared residuals
  double time_s = 0;
  std::string termination;  // Ceres's name for the termination type
  std::string message;      // Ceres's own explanation

  // The iterations after the starting point.
  int steps() const { return iterations > 0 ? iterations - 1 : 0; }
  // The sum of squared residuals (chi-square for whitened residuals).
  double chi2() const { return 2 * final_cost; }
};

// Runs the solver on `problem`.
SolveSummary solve_least_squares(ceres::Problem& problem, const SolverSettings& settings = {});

// "<what> did not converge (<termination> after <iterations> iterations):
// <message>", the fits' message for a solve that did not converge.
std::string not_converged_message(const SolveSummary& summary, const std::string& what);

// The residual variance: the sum of squared residuals 2 * final_cost per
// degree of freedom, observations - parameters (at least 1).
double residual_variance(double final_cost, double observations, double parameters);

// The covariance (J^T J)^-1 of the given parameter blocks (of the given
// sizes), concatenated in order, by Ceres's dense SVD at the problem's
// current values, multiplied by `scale` (the residual variance for
// residuals not whitened, or a chi-square's inflation). nullopt when it
// cannot be computed (the parameters are not identifiable from the data).
std::optional<Eigen::MatrixXd> parameter_covariance(ceres::Problem& problem,
                                                    const std::vector<double*>& blocks,
                                                    const std::vector<int>& sizes,
                                                    double scale = 1.0);

// The problem linearised at its current values, over `blocks` (all the
// problem's blocks when empty), in the tangent space of each block's
// manifold: the residuals and J^T J. `finite` is false when the cost or a
// Jacobian entry is not finite (jtj is then empty).
struct Linearisation {
  bool finite = false;
  std::vector<double> residuals;
  Eigen::MatrixXd jtj;
};
Linearisation linearise(ceres::Problem& problem, const std::vector<double*>& blocks = {});

// The pseudo-inverse of a symmetric positive semi-definite matrix by its
// eigen-decomposition, the directions with an eigenvalue below 1e-14 of the
// largest dropped (as ceres::Covariance's DENSE_SVD with null_space_rank
// -1). nullopt when the largest eigenvalue is not positive.
std::optional<Eigen::MatrixXd> pseudo_inverse(const Eigen::MatrixXd& psd);

}  // namespace boram
