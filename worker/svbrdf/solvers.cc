#include "worker/svbrdf/solvers.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <vector>

#include "absl/strings/str_cat.h"

namespace svbrdf::worker {
namespace {

double Objective(const Eigen::MatrixXd& q, const Eigen::VectorXd& c, const Eigen::VectorXd& x) {
  return 0.5 * x.dot(q * x) - c.dot(x);
}

// Solves the equality-constrained problem on the free set F: min 0.5 z^T Q_FF z - c_F^T z
// s.t. sum(z) = 1, through its KKT system. Returns false when the system is singular.
bool SolveOnFace(const Eigen::MatrixXd& q, const Eigen::VectorXd& c, const std::vector<int>& free,
                 Eigen::VectorXd* z) {
  const int m = static_cast<int>(free.size());
  Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(m + 1, m + 1);
  Eigen::VectorXd rhs(m + 1);
  for (int a = 0; a < m; ++a) {
    for (int b = 0; b < m; ++b) kkt(a, b) = q(free[a], free[b]);
    kkt(a, m) = 1;
    kkt(m, a) = 1;
    rhs[a] = c[free[a]];
  }
  rhs[m] = 1;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(kkt);
  if (!lu.isInvertible()) return false;
  *z = lu.solve(rhs).head(m);
  return z->allFinite();
}

}  // namespace

absl::StatusOr<QpResult> NonNegativeQp(const Eigen::MatrixXd& q, const Eigen::VectorXd& c,
                                       int max_iterations) {
  const int n = static_cast<int>(c.size());
  if (q.rows() != n || q.cols() != n) {
    return absl::InvalidArgumentError(absl::StrCat("NonNegativeQp: Q is ", q.rows(), "x", q.cols(),
                                                   " but c has ", n, " entries"));
  }
  if (max_iterations <= 0) max_iterations = 3 * n + 10;
  const double scale = std::max(q.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  const double tol = 1e-12 * scale * std::max(1.0, c.cwiseAbs().maxCoeff() / scale);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  std::vector<bool> passive(n, false);
  QpResult result;
  for (int outer = 0; outer < max_iterations; ++outer) {
    result.iterations = outer + 1;
    // Gradient of the negated objective: c - Q x (the "dual" w of Lawson-Hanson).
    const Eigen::VectorXd w = c - q * x;
    int best = -1;
    double best_w = tol;
    for (int i = 0; i < n; ++i) {
      if (!passive[i] && w[i] > best_w) {
        best_w = w[i];
        best = i;
      }
    }
    if (best < 0) break;  // KKT satisfied
    passive[best] = true;
    // Inner loop: solve on the passive set, step back while the solution leaves the orthant.
    for (int inner = 0; inner < max_iterations; ++inner) {
      std::vector<int> p;
      for (int i = 0; i < n; ++i) {
        if (passive[i]) p.push_back(i);
      }
      const int m = static_cast<int>(p.size());
      Eigen::MatrixXd qp(m, m);
      Eigen::VectorXd cp(m);
      for (int a = 0; a < m; ++a) {
        cp[a] = c[p[a]];
        for (int b = 0; b < m; ++b) qp(a, b) = q(p[a], p[b]);
      }
      // Semi-definite Q: a tiny relative ridge keeps LDLT well defined.
      qp.diagonal().array() += 1e-14 * scale;
      const Eigen::VectorXd z = qp.ldlt().solve(cp);
      bool feasible = true;
      for (int a = 0; a < m; ++a) feasible &= z[a] > 0;
      if (feasible) {
        x.setZero();
        for (int a = 0; a < m; ++a) x[p[a]] = z[a];
        break;
      }
      double alpha = 1.0;
      for (int a = 0; a < m; ++a) {
        if (z[a] <= 0) alpha = std::min(alpha, x[p[a]] / (x[p[a]] - z[a]));
      }
      for (int a = 0; a < m; ++a) {
        x[p[a]] += alpha * (z[a] - x[p[a]]);
        if (x[p[a]] <= 1e-15 * std::max(1.0, x.cwiseAbs().maxCoeff())) {
          x[p[a]] = 0;
          passive[p[a]] = false;
        }
      }
    }
    if (outer + 1 == max_iterations) {
      return absl::InternalError(
          absl::StrCat("NonNegativeQp did not converge in ", max_iterations, " iterations"));
    }
  }
  result.x = x;
  result.objective = Objective(q, c, x);
  return result;
}

absl::StatusOr<QpResult> SimplexQp(const Eigen::MatrixXd& q_in, const Eigen::VectorXd& c,
                                   double ridge) {
  const int n = static_cast<int>(c.size());
  if (n == 0 || q_in.rows() != n || q_in.cols() != n) {
    return absl::InvalidArgumentError(absl::StrCat("SimplexQp: Q is ", q_in.rows(), "x",
                                                   q_in.cols(), " but c has ", n, " entries"));
  }
  Eigen::MatrixXd q = q_in;
  q.diagonal().array() += ridge * std::max(1.0, q_in.diagonal().cwiseAbs().maxCoeff());
  // Start at the best vertex e_j of the simplex.
  int start = 0;
  double best = std::numeric_limits<double>::infinity();
  for (int j = 0; j < n; ++j) {
    const double f = 0.5 * q(j, j) - c[j];
    if (f < best) {
      best = f;
      start = j;
    }
  }
  Eigen::VectorXd w = Eigen::VectorXd::Zero(n);
  w[start] = 1;
  std::vector<bool> free(n, false);
  free[start] = true;
  QpResult result;
  const int max_iterations = 10 * n + 20;
  for (int it = 0; it < max_iterations; ++it) {
    result.iterations = it + 1;
    std::vector<int> f;
    for (int i = 0; i < n; ++i) {
      if (free[i]) f.push_back(i);
    }
    Eigen::VectorXd z;
    if (!SolveOnFace(q, c, f, &z)) {
      return absl::InternalError("SimplexQp: singular face system; increase the ridge");
    }
    bool feasible = true;
    for (double v : z) feasible &= v >= 0;
    if (feasible) {
      w.setZero();
      for (size_t a = 0; a < f.size(); ++a) w[f[a]] = z[a];
      // Multiplier of the equality: for free i, (Qw - c)_i + nu = 0.
      const Eigen::VectorXd g = q * w - c;
      const double nu = -g[f[0]];
      // A fixed coordinate can lower the objective when g_i + nu < 0.
      int enter = -1;
      double most = -1e-12 * std::max(1.0, std::abs(nu));
      for (int i = 0; i < n; ++i) {
        if (!free[i] && g[i] + nu < most) {
          most = g[i] + nu;
          enter = i;
        }
      }
      if (enter < 0) {
        result.x = w;
        result.objective = Objective(q_in, c, w);
        return result;
      }
      free[enter] = true;
      continue;
    }
    // Step from w toward z until a coordinate hits zero; fix it there.
    double alpha = 1.0;
    int leave = -1;
    for (size_t a = 0; a < f.size(); ++a) {
      if (z[a] < 0) {
        const double t = w[f[a]] / (w[f[a]] - z[a]);
        if (t < alpha) {
          alpha = t;
          leave = f[a];
        }
      }
    }
    for (size_t a = 0; a < f.size(); ++a) w[f[a]] += alpha * (z[a] - w[f[a]]);
    if (leave >= 0) {
      w[leave] = 0;
      free[leave] = false;
    }
    // Keep exactly on the simplex despite round-off.
    w = w.cwiseMax(0.0);
    w /= w.sum();
  }
  return absl::InternalError(
      absl::StrCat("SimplexQp did not converge in ", max_iterations, " iterations"));
}

QpResult SimplexQpByEnumeration(const Eigen::MatrixXd& q_in, const Eigen::VectorXd& c,
                                double ridge) {
  const int n = static_cast<int>(c.size());
  Eigen::MatrixXd q = q_in;
  q.diagonal().array() += ridge * std::max(1.0, q_in.diagonal().cwiseAbs().maxCoeff());
  QpResult best;
  best.objective = std::numeric_limits<double>::infinity();
  for (int mask = 1; mask < (1 << n); ++mask) {
    std::vector<int> f;
    for (int i = 0; i < n; ++i) {
      if (mask & (1 << i)) f.push_back(i);
    }
    Eigen::VectorXd z;
    if (!SolveOnFace(q, c, f, &z)) continue;
    if ((z.array() < -1e-12).any()) continue;
    Eigen::VectorXd w = Eigen::VectorXd::Zero(n);
    for (size_t a = 0; a < f.size(); ++a) w[f[a]] = std::max(0.0, z[a]);
    const double obj = Objective(q_in, c, w);
    if (obj < best.objective) {
      best.objective = obj;
      best.x = w;
    }
    ++best.iterations;
  }
  return best;
}

Eigen::VectorXd TableFromIncrements(const Eigen::VectorXd& delta) {
  Eigen::VectorXd t(delta.size());
  double sum = 0;
  for (int k = static_cast<int>(delta.size()) - 1; k >= 0; --k) {
    sum += delta[k];
    t[k] = sum;
  }
  return t;
}

Eigen::VectorXd IncrementsFromTable(const Eigen::VectorXd& table) {
  Eigen::VectorXd d(table.size());
  const int n = static_cast<int>(table.size());
  for (int k = 0; k < n; ++k) d[k] = table[k] - (k + 1 < n ? table[k + 1] : 0.0);
  return d;
}

}  // namespace svbrdf::worker
