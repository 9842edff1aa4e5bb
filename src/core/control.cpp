#include "core/control.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <unsupported/Eigen/MatrixFunctions>

#include "core/error.hpp"

namespace boram {
namespace {

std::string show(std::complex<double> z) {
  std::ostringstream out;
  out.precision(6);
  out << z.real();
  if (z.imag() != 0) out << (z.imag() < 0 ? " - " : " + ") << std::abs(z.imag()) << "i";
  return out.str();
}

int numerical_rank(const Eigen::MatrixXd& M, Eigen::VectorXd* singular_values = nullptr) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(M);
  const Eigen::VectorXd& s = svd.singularValues();
  if (singular_values) *singular_values = s;
  if (s.size() == 0) return 0;
  double tol = static_cast<double>(std::max(M.rows(), M.cols())) *
               std::numeric_limits<double>::epsilon() * s(0);
  int rank = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i) rank += s(i) > tol ? 1 : 0;
  return rank;
}

}  // namespace

DiscreteSystem zero_order_hold(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double ts_s) {
  if (!(ts_s > 0) || !std::isfinite(ts_s)) {
    std::ostringstream why;
    why << "sample period " << ts_s << " s must be positive and finite";
    throw Error(why.str());
  }
  const Eigen::Index n = A.rows(), m = B.cols();
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + m, n + m);
  M.topLeftCorner(n, n) = A * ts_s;
  M.topRightCorner(n, m) = B * ts_s;
  Eigen::MatrixXd E = M.exp();
  return {E.topLeftCorner(n, n), E.topRightCorner(n, m)};
}

DelayedDiscreteSystem zero_order_hold_delayed(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                              double ts_s, double delay_s) {
  const DiscreteSystem whole = zero_order_hold(A, B, ts_s);
  if (!(delay_s >= 0) || !(delay_s < ts_s)) {
    std::ostringstream why;
    why << "input delay " << delay_s << " s must be in [0, Ts = " << ts_s << " s)";
    throw Error(why.str());
  }
  DelayedDiscreteSystem out;
  out.Ad = whole.Ad;
  if (delay_s == 0) {
    out.Gamma0 = whole.Bd;
    out.Gamma1 = Eigen::MatrixXd::Zero(B.rows(), B.cols());
    return out;
  }
  const DiscreteSystem rest = zero_order_hold(A, B, ts_s - delay_s);  // after the new input
  const DiscreteSystem held = zero_order_hold(A, B, delay_s);         // the old input's part
  out.Gamma0 = rest.Bd;
  out.Gamma1 = rest.Ad * held.Bd;
  return out;
}

Controllability controllability(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  const Eigen::Index n = A.rows(), m = B.cols();
  Controllability c;
  c.matrix.resize(n, n * m);
  Eigen::MatrixXd block = B;
  for (Eigen::Index k = 0; k < n; ++k) {
    c.matrix.middleCols(k * m, m) = block;
    block = A * block;
  }
  Eigen::VectorXd s;
  c.rank = numerical_rank(c.matrix, &s);
  c.condition_number = c.rank < n ? std::numeric_limits<double>::infinity() : s(0) / s(n - 1);
  return c;
}

bool is_stabilisable_discrete(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  const Eigen::Index n = A.rows(), m = B.cols();
  for (std::complex<double> z : eigenvalues(A)) {
    if (std::abs(z) < 1.0 - 1e-9) continue;
    Eigen::MatrixXcd pbh(n, n + m);
    pbh.leftCols(n) = z * Eigen::MatrixXcd::Identity(n, n) - A.cast<std::complex<double>>();
    pbh.rightCols(m) = B.cast<std::complex<double>>();
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(pbh);
    const auto& s = svd.singularValues();
    double tol = 1e-10 * std::max(1.0, s(0));
    if (s(n - 1) <= tol) return false;
  }
  return true;
}

DareSolution solve_dare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                        const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R) {
  const Eigen::Index n = A.rows();
  if ((Q - Q.transpose()).norm() > 1e-12 * std::max(1.0, Q.norm())) {
    throw Error("state weight Q must be symmetric");
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> q_eig(Q);
  if (q_eig.eigenvalues().minCoeff() < -1e-12 * std::max(1.0, Q.norm())) {
    throw Error("state weight Q must be positive semi-definite (a negative weight was given)");
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> r_eig(R);
  if (!(r_eig.eigenvalues().minCoeff() > 0)) {
    throw Error("input weight R must be positive");
  }
  if (!is_stabilisable_discrete(A, B)) {
    throw Error("the system is not stabilisable: an unstable mode cannot be moved by the input");
  }
  // Structured doubling: A_k -> 0, G_k -> the dual solution, H_k -> P.
  Eigen::MatrixXd Ak = A;
  Eigen::MatrixXd Gk = B * R.ldlt().solve(B.transpose());
  Eigen::MatrixXd Hk = Q;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  DareSolution out;
  for (out.iterations = 1; out.iterations <= 200; ++out.iterations) {
    Eigen::PartialPivLU<Eigen::MatrixXd> W(I + Gk * Hk);
    Eigen::MatrixXd WinvA = W.solve(Ak);
    Eigen::MatrixXd WinvG = W.solve(Gk);
    Eigen::MatrixXd Hnext = Hk + Ak.transpose() * Hk * WinvA;
    Eigen::MatrixXd Gnext = Gk + Ak * WinvG * Ak.transpose();
    Eigen::MatrixXd Anext = Ak * WinvA;
    double change = (Hnext - Hk).norm() / std::max(Hnext.norm(), 1e-300);
    Hk = 0.5 * (Hnext + Hnext.transpose());
    Gk = 0.5 * (Gnext + Gnext.transpose());
    Ak = Anext;
    if (!Hk.allFinite()) break;
    if (change < 1e-15 || Ak.norm() < 1e-300) break;
  }
  out.P = Hk;
  if (!out.P.allFinite()) {
    throw Error("the Riccati equation has no stabilising solution (the iteration diverged)");
  }
  const Eigen::MatrixXd& P = out.P;
  Eigen::MatrixXd S = R + B.transpose() * P * B;
  Eigen::MatrixXd res =
      A.transpose() * P * A - P - A.transpose() * P * B * S.ldlt().solve(B.transpose() * P * A) + Q;
  out.relative_residual = res.norm() / std::max(P.norm(), 1e-300);
  Eigen::MatrixXd K = dlqr_gain(A, B, R, P);
  for (std::complex<double> z : eigenvalues(A - B * K)) {
    if (!(std::abs(z) < 1.0 - 1e-9)) {
      throw Error("the Riccati equation has no stabilising solution: closed-loop pole at z = " +
                  show(z) + " (is every unstable or marginal mode weighted in Q?)");
    }
  }
  if (!(out.relative_residual < 1e-8)) {
    throw Error("the Riccati iteration did not converge (relative residual " +
                std::to_string(out.relative_residual) + ")");
  }
  return out;
}

Eigen::MatrixXd dlqr_gain(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                          const Eigen::MatrixXd& R, const Eigen::MatrixXd& P) {
  Eigen::MatrixXd S = R + B.transpose() * P * B;
  return S.ldlt().solve(B.transpose() * P * A);
}

double reference_gain(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& K,
                      const Eigen::RowVectorXd& C) {
  const Eigen::Index n = A.rows();
  Eigen::MatrixXd closed = Eigen::MatrixXd::Identity(n, n) - A + B * K;
  double dc = (C * closed.partialPivLu().solve(B))(0, 0);
  if (!std::isfinite(dc) || std::abs(dc) < 1e-12) {
    throw Error("the closed loop has no steady-state gain to the reference output");
  }
  return 1.0 / dc;
}

std::vector<std::complex<double>> eigenvalues(const Eigen::MatrixXd& M) {
  Eigen::EigenSolver<Eigen::MatrixXd> solver(M, false);
  std::vector<std::complex<double>> out;
  for (Eigen::Index i = 0; i < solver.eigenvalues().size(); ++i) {
    out.push_back(solver.eigenvalues()(i));
  }
  std::sort(out.begin(), out.end(), [](auto a, auto b) {
    if (std::abs(a) != std::abs(b)) return std::abs(a) > std::abs(b);
    if (a.real() != b.real()) return a.real() > b.real();
    return a.imag() > b.imag();
  });
  return out;
}

PoleInfo describe_discrete_pole(std::complex<double> z, double ts_s) {
  PoleInfo p;
  p.z = z;
  p.magnitude = std::abs(z);
  if (p.magnitude == 0) {
    p.damping_ratio = 1;
    p.natural_freq_rad_s = std::numeric_limits<double>::infinity();
    p.time_constant_s = 0;
    return p;
  }
  std::complex<double> s = std::log(z) / ts_s;
  p.natural_freq_rad_s = std::abs(s);
  p.damping_ratio = p.natural_freq_rad_s > 0 ? -s.real() / p.natural_freq_rad_s : 1.0;
  p.time_constant_s = s.real() < 0 ? -1.0 / s.real() : std::numeric_limits<double>::infinity();
  return p;
}

}  // namespace boram
