// The small constrained least-squares solvers of the SVBRDF fit (Nam et al. 2018, section 4):
// non-negative least squares (for the basis BRDFs: diffuse albedo and the increments of a
// monotone lobe) and least squares on the probability simplex (for per-vertex blending weights).
// All work on normal equations (Q = A^T A, c = A^T b), which the callers accumulate over
// millions of observations without storing A.
#pragma once

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace svbrdf::worker {

struct QpResult {
  Eigen::VectorXd x;
  int iterations = 0;
  double objective = 0;  // 0.5 x^T Q x - c^T x
};

// min_x 0.5 x^T Q x - c^T x  subject to x >= 0, Q symmetric positive semi-definite (n x n).
// Lawson-Hanson active set on the normal equations. Exact up to round-off; fails (INTERNAL) only
// when it does not converge within `max_iterations` (3n by default).
absl::StatusOr<QpResult> NonNegativeQp(const Eigen::MatrixXd& q, const Eigen::VectorXd& c,
                                       int max_iterations = 0);

// min_w 0.5 w^T Q w - c^T w  subject to w >= 0 and sum(w) = 1 (the simplex), by a primal
// active-set method started at the best vertex of the simplex. Exact for the small B (<= 16) of
// the weights problem; `ridge` is added to Q's diagonal so that bases that look alike at a vertex
// do not make the problem singular.
absl::StatusOr<QpResult> SimplexQp(const Eigen::MatrixXd& q, const Eigen::VectorXd& c,
                                   double ridge = 1e-12);

// The reference answer for SimplexQp by enumerating every support (2^B - 1 faces of the simplex):
// for tests and as a fallback for tiny B.
QpResult SimplexQpByEnumeration(const Eigen::MatrixXd& q, const Eigen::VectorXd& c,
                                double ridge = 1e-12);

// Maps monotone-lobe increments delta (>= 0) to the table T_k = sum_{j >= k} delta_j
// (non-negative and non-increasing), and back.
Eigen::VectorXd TableFromIncrements(const Eigen::VectorXd& delta);
Eigen::VectorXd IncrementsFromTable(const Eigen::VectorXd& table);

}  // namespace svbrdf::worker
