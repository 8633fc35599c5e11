#include "worker/svbrdf/split.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <deque>
#include <span>

#include "absl/strings/str_format.h"

namespace svbrdf::worker {
namespace {

// How much narrower, wider, brighter or dimmer the two versions of a split basis are: a small
// step each way, which tells a vertex's direction (the refits after the split go the distance);
// a factor of 2 made every vertex's cost worse on both sides.
constexpr double kWidthFactor = 1.25;
constexpr double kHeightFactor = 1.25;

// Two versions of one basis that a split chooses between.
struct Candidate {
  int basis = 0;
  const char* what = "";
  common::BasisBrdf first, second;
};

common::BasisBrdf ScaledLobeHeight(const common::BasisBrdf& basis, double factor) {
  common::BasisBrdf scaled = basis;
  for (common::Rgb& t : scaled.specular) t *= factor;
  return scaled;
}

std::vector<Candidate> Candidates(const common::Materials& materials) {
  std::vector<Candidate> candidates;
  for (int b = 0; b < static_cast<int>(materials.bases.size()); ++b) {
    const common::BasisBrdf& basis = materials.bases[b];
    candidates.push_back({b, "narrower or wider",
                          ScaledLobeWidth(basis, materials.model, kWidthFactor),
                          ScaledLobeWidth(basis, materials.model, 1 / kWidthFactor)});
    candidates.push_back({b, "brighter or dimmer", ScaledLobeHeight(basis, kHeightFactor),
                          ScaledLobeHeight(basis, 1 / kHeightFactor)});
  }
  return candidates;
}

// A vertex's training cost: its samples' weighted squared residuals, censored channels
// one-sided.
double VertexCost(const common::Materials& materials, std::span<const float> weights,
                  const Eigen::Vector3d& normal, std::span<const Observation> samples,
                  const Eigen::Vector3f& ambient) {
  double cost = 0;
  for (const Observation& s : samples) {
    const common::Rgb p = PredictSample(materials, weights, normal, s, ambient);
    for (int c = 0; c < 3; ++c) cost += s.weight * std::pow(CensoredResidual(s, c, p[c]), 2);
  }
  return cost;
}

// The basis of largest weight at each vertex.
std::vector<int> Dominant(const Weights& weights) {
  std::vector<int> dominant(weights.size(), 0);
  for (size_t v = 0; v < weights.size(); ++v) {
    dominant[v] = static_cast<int>(std::max_element(weights[v].begin(), weights[v].end()) -
                                   weights[v].begin());
  }
  return dominant;
}

// Per vertex of basis `candidate.basis`: its costs with that basis replaced by the first and
// by the second version (0 elsewhere).
void VersionCosts(const FitProblem& problem, const FitState& state,
                  const std::vector<int>& dominant, const Candidate& candidate,
                  std::vector<double>* first, std::vector<double>* second) {
  common::Materials with_first = state.materials, with_second = state.materials;
  with_first.bases[candidate.basis] = candidate.first;
  with_second.bases[candidate.basis] = candidate.second;
  const Observations& train = *problem.train;
  first->assign(train.NumVertices(), 0);
  second->assign(train.NumVertices(), 0);
  tbb::parallel_for(size_t{0}, train.NumVertices(), [&](size_t v) {
    if (dominant[v] != candidate.basis) return;
    const auto samples = train.OfVertex(v);
    (*first)[v] =
        VertexCost(with_first, state.weights[v], state.normals[v], samples, state.ambient);
    (*second)[v] =
        VertexCost(with_second, state.weights[v], state.normals[v], samples, state.ambient);
  });
}

// Two rounds of adding the 1-ring's values: a vertex's sum over about its 2-ring.
std::vector<double> Pooled(const std::vector<std::vector<int>>& neighbours,
                           std::vector<double> values) {
  for (int round = 0; round < 2; ++round) {
    std::vector<double> next = values;
    for (size_t v = 0; v < values.size(); ++v) {
      for (int j : neighbours[v]) next[v] += values[j];
    }
    values = std::move(next);
  }
  return values;
}

// How a basis' vertices would part between two versions of it.
struct Parting {
  // Per vertex of the basis: 1 for the first version, 2 for the second, from the pooled costs
  // where they differ by min_contrast, else from the nearest such vertex of the basis (breadth
  // first over the mesh), else the more common choice; 0 elsewhere.
  std::vector<int> choice;
  std::vector<uint8_t> decided;  // the choice is the vertex's own (pooled) preference
  int firsts = 0, seconds = 0;
  // Sum over the basis' vertices of |pooled cost difference| / sum of pooled costs: how much
  // its vertices disagree about which way the basis should move.
  double disagreement = 0;
};

Parting Part(const FitProblem& problem, const std::vector<int>& dominant, int basis,
             const std::vector<double>& first, const std::vector<double>& second,
             double min_contrast) {
  const auto& neighbours = *problem.neighbours;
  const size_t nv = dominant.size();
  std::vector<double> difference(nv), total(nv);
  for (size_t v = 0; v < nv; ++v) {
    difference[v] = first[v] - second[v];
    total[v] = first[v] + second[v];
  }
  difference = Pooled(neighbours, std::move(difference));
  total = Pooled(neighbours, std::move(total));
  Parting parting;
  parting.choice.assign(nv, 0);
  parting.decided.assign(nv, 0);
  std::deque<size_t> frontier;
  double disagree = 0, all = 0;
  for (size_t v = 0; v < nv; ++v) {
    if (dominant[v] != basis) continue;
    disagree += std::abs(difference[v]);
    all += total[v];
    if (std::abs(difference[v]) < min_contrast * total[v]) continue;
    parting.choice[v] = difference[v] < 0 ? 1 : 2;
    parting.decided[v] = 1;
    frontier.push_back(v);
  }
  parting.disagreement = all > 0 ? disagree / all : 0;
  while (!frontier.empty()) {
    const size_t v = frontier.front();
    frontier.pop_front();
    for (int j : neighbours[v]) {
      if (dominant[j] != basis || parting.choice[j] != 0) continue;
      parting.choice[j] = parting.choice[v];
      frontier.push_back(j);
    }
  }
  int decided_firsts = 0, decided_all = 0;
  for (size_t v = 0; v < nv; ++v) {
    decided_firsts += parting.decided[v] && parting.choice[v] == 1;
    decided_all += parting.decided[v];
  }
  for (size_t v = 0; v < nv; ++v) {
    if (dominant[v] != basis) continue;
    if (parting.choice[v] == 0) parting.choice[v] = 2 * decided_firsts >= decided_all ? 1 : 2;
    ++(parting.choice[v] == 1 ? parting.firsts : parting.seconds);
  }
  return parting;
}

// The candidate whose basis' vertices disagree most about it, of those that part the basis (one
// version better everywhere is a better basis, not two); -1 if none does.
int MostDisagreed(const FitProblem& problem, const FitState& state,
                  const std::vector<int>& dominant, const std::vector<Candidate>& candidates,
                  const SplitOptions& options, Parting* parting) {
  int best = -1;
  for (size_t k = 0; k < candidates.size(); ++k) {
    std::vector<double> first, second;
    VersionCosts(problem, state, dominant, candidates[k], &first, &second);
    Parting p = Part(problem, dominant, candidates[k].basis, first, second, options.min_contrast);
    if (std::min(p.firsts, p.seconds) < options.min_share * (p.firsts + p.seconds)) continue;
    if (best < 0 || p.disagreement > parting->disagreement) {
      best = static_cast<int>(k);
      *parting = std::move(p);
    }
  }
  return best;
}

}  // namespace

common::BasisBrdf ScaledLobeWidth(const common::BasisBrdf& basis, const common::LobeModel& model,
                                  double factor) {
  common::BasisBrdf scaled = basis;
  for (int k = 0; k < static_cast<int>(scaled.specular.size()); ++k) {
    scaled.specular[k] =
        factor * factor * common::LookupSpecular(basis, model, factor * model.BinTheta(k));
  }
  return scaled;
}

std::optional<FitRun> SplitRun(const FitProblem& problem, const FitRun& from,
                               const std::vector<Eigen::Vector3d>& initial_normals,
                               const SplitOptions& options, std::string* description) {
  const FitState& state = from.best;
  const Observations& train = *problem.train;
  if (state.materials.bases.empty() || state.weights.size() != train.NumVertices()) {
    return std::nullopt;
  }
  const std::vector<int> dominant = Dominant(state.weights);
  const std::vector<Candidate> candidates = Candidates(state.materials);
  Parting parting;
  const int best = MostDisagreed(problem, state, dominant, candidates, options, &parting);
  if (best < 0 || parting.disagreement < options.min_disagreement) {
    if (description != nullptr) {
      *description =
          best < 0 ? "no split parts a basis"
                   : absl::StrFormat(
                         "no split: the most disagreed (basis %d, %s) at "
                         "%.1f%%",
                         candidates[best].basis, candidates[best].what, 100 * parting.disagreement);
    }
    return std::nullopt;
  }

  const Candidate& split = candidates[best];
  const int b = split.basis;
  const int added = from.num_bases;  // the second version's index
  const std::vector<int>& choice = parting.choice;
  const std::vector<uint8_t>& decided = parting.decided;
  FitRun run;
  run.num_bases = from.num_bases + 1;
  run.current.materials = state.materials;
  run.current.materials.bases[b] = split.first;
  run.current.materials.bases.push_back(split.second);
  run.current.normals = initial_normals;
  run.current.ambient = state.ambient;
  run.current.weights = state.weights;
  run.core.assign(train.NumVertices(), 1);
  int seconds = 0, undecided = 0;
  for (size_t v = 0; v < run.current.weights.size(); ++v) {
    std::vector<float>& w = run.current.weights[v];
    w.push_back(0.f);
    if (choice[v] == 2) {
      std::swap(w[b], w[added]);
      ++seconds;
    }
    if (dominant[v] == b && !decided[v]) {
      run.core[v] = 0;  // its choice is a guess: the first bases are fitted without it
      ++undecided;
    }
  }
  if (description != nullptr) {
    int of_basis = 0;
    for (int d : dominant) of_basis += d == b;
    *description = absl::StrFormat(
        "basis %d split (%s; its vertices' costs disagree by %.1f%%): %d of its %d vertices to "
        "the new basis, %d decided by neighbours",
        b, split.what, 100 * parting.disagreement, seconds, of_basis, undecided);
  }
  return run;
}

}  // namespace svbrdf::worker
