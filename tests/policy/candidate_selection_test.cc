// Candidate selection at run time (core/policy/candidate_selection.h): which candidate each call
// executes, on a Policy whose sampler returns known candidates, and select_by_overlap against
// Frobenius distances computed here.
#include "efflow/policy/candidate_selection.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <set>

#include "../support/no_condition_encoder.h"

namespace efflow {
namespace {

constexpr int64_t kCandidates = 5, kHorizon = 16, kActionDim = 2;

using test_support::NoCondition;

class UnusedField : public VelocityField {
 public:
  std::string type_name() const override { return "UnusedField"; }
  void build(const PolicyShapes&, const ConditionSpec&, Rng&) override {}
  Tensor forward(const Tensor& x, const Tensor&, const Tensor&, const Tensor&) const override {
    return x;
  }
};

class UnusedObjective : public Objective {
 public:
  LossTerms loss(const VelocityField&, const Tensor&, const Tensor&, Rng&,
                 const TrainingProgress&) const override {
    ADD_FAILURE() << "loss() is not part of candidate selection";
    return {};
  }
  std::string default_sampler() const override { return "scripted"; }
};

// Shift of call c: candidate j's second half continues into candidate (j + shift(c)) % m of the
// next call.
int64_t shift(int64_t call) { return 1 + call % 3; }

// The value of candidate j at call c, step s, action dim d. Dim 0 makes the overlap argmin
// known: steps [0, 8) hold j, steps [8, 16) hold (j + shift(c)) % m, so after executing j the
// next call's closest candidate is (j + shift(c)) % m (distance 0; every other >= 8). Dim 1
// tags each step with a small id (changes the distances by < 0.1) so the executed window can
// be told apart step by step.
double scripted_value(int64_t call, int64_t j, int64_t s, int64_t d) {
  if (d == 1) return 1e-4 * static_cast<double>(100 * (call % 10) + 10 * j + s);
  return static_cast<double>(s < 8 ? j : (j + shift(call)) % kCandidates);
}

class ScriptedSampler : public Sampler {
 public:
  Tensor sample(const VelocityField&, const Tensor&, const Tensor& x0, int, Rng&,
                SampleTrace*) const override {
    EXPECT_EQ(x0.shape(), (Shape{kCandidates, kHorizon, kActionDim}));
    std::vector<double> values;
    for (int64_t j = 0; j < kCandidates; ++j) {
      for (int64_t s = 0; s < kHorizon; ++s) {
        for (int64_t d = 0; d < kActionDim; ++d) values.push_back(scripted_value(calls_, j, s, d));
      }
    }
    ++calls_;
    return Tensor::from_vector(x0.shape(), std::span<const double>(values)).to(x0.dtype());
  }
  void restart() const { calls_ = 0; }

 private:
  mutable int64_t calls_ = 0;
};

struct ScriptedPolicy {
  std::shared_ptr<ScriptedSampler> sampler = std::make_shared<ScriptedSampler>();
  std::unique_ptr<Policy> policy;
  ScriptedPolicy() {
    PolicyComponents c;
    c.encoder = std::make_shared<NoCondition>();
    c.field = std::make_shared<UnusedField>();
    c.objective = std::make_shared<UnusedObjective>();
    c.sampler = sampler;
    PolicyShapes shapes;
    shapes.action_dim = kActionDim;
    shapes.horizon = kHorizon;
    shapes.obs_horizon = 1;
    shapes.action_layout = PlanarLayout::planar2();
    Rng rng(0);
    policy = std::make_unique<Policy>(std::move(c), shapes, rng);
  }
};

CandidateSelectionOptions options() {
  CandidateSelectionOptions o;  // the paper's: m = 5, k = 10, overlap [8, 16), execute [1, 9)
  o.candidates = kCandidates;
  return o;
}

// The choices of `calls` consecutive act() calls with `seed`.
std::vector<int64_t> choices(uint64_t seed, int64_t calls) {
  ScriptedPolicy p;
  CandidateSelectionRuntime runtime(*p.policy, options(), seed);
  std::vector<int64_t> out;
  for (int64_t c = 0; c < calls; ++c) {
    runtime.act({});
    out.push_back(runtime.last_choice());
  }
  return out;
}

TEST(CandidateSelectionRuntime, PicksTheClosestContinuationBetweenRandomResets) {
  for (uint64_t seed : {1u, 2u, 3u}) {
    const std::vector<int64_t> chosen = choices(seed, 25);
    for (int64_t c = 0; c < 25; ++c) {
      ASSERT_GE(chosen[c], 0);
      ASSERT_LT(chosen[c], kCandidates);
      if (c % 10 == 0) continue;  // random
      EXPECT_EQ(chosen[c], (chosen[c - 1] + shift(c - 1)) % kCandidates)
          << "seed " << seed << ", call " << c;
    }
  }
}

TEST(CandidateSelectionRuntime, CallsZeroTenAndTwentyPickAtRandomVaryingWithTheSeed) {
  std::set<int64_t> first_picks;
  int64_t reset_picks_not_argmin = 0;
  for (uint64_t seed = 1; seed <= 8; ++seed) {
    const std::vector<int64_t> chosen = choices(seed, 21);
    first_picks.insert(chosen[0]);
    for (int64_t c : {10, 20}) {
      if (chosen[c] != (chosen[c - 1] + shift(c - 1)) % kCandidates) ++reset_picks_not_argmin;
    }
    EXPECT_EQ(choices(seed, 21), chosen) << "same seed, same choices";
  }
  EXPECT_GT(first_picks.size(), 1u) << "the first pick does not depend on the seed";
  // Argmin at calls 10 and 20 would match the continuation every time (16 of 16).
  EXPECT_GT(reset_picks_not_argmin, 4) << "calls 10 and 20 look like argmin picks";
}

TEST(CandidateSelectionRuntime, ExecutesStepsOneToNineOfTheChosenCandidate) {
  ScriptedPolicy p;
  CandidateSelectionRuntime runtime(*p.policy, options(), 4);
  for (int64_t c = 0; c < 12; ++c) {
    const Tensor executed = runtime.act({});
    ASSERT_EQ(executed.shape(), (Shape{8, kActionDim}));
    const int64_t j = runtime.last_choice();
    const std::vector<double> got = executed.to_vector();
    const std::vector<double> whole = runtime.last_prediction().to_vector();
    ASSERT_EQ(whole.size(), static_cast<size_t>(kHorizon * kActionDim));
    for (int64_t s = 0; s < 8; ++s) {
      for (int64_t d = 0; d < kActionDim; ++d) {
        EXPECT_NEAR(got[s * kActionDim + d], scripted_value(c, j, s + 1, d), 1e-6)
            << "call " << c << ", executed step " << s << ", dim " << d;
      }
    }
    for (int64_t s = 0; s < kHorizon; ++s) {
      EXPECT_NEAR(whole[s * kActionDim + 1], scripted_value(c, j, s, 1), 1e-6) << "step " << s;
    }
  }
}

TEST(CandidateSelectionRuntime, ResetStartsAnEpisodeWithARandomPickAndCountsAgain) {
  int64_t not_continuation = 0;
  for (uint64_t seed = 1; seed <= 8; ++seed) {
    ScriptedPolicy p;
    CandidateSelectionRuntime runtime(*p.policy, options(), seed);
    for (int c = 0; c < 4; ++c) runtime.act({});
    const int64_t before = runtime.last_choice();
    runtime.reset();
    EXPECT_EQ(runtime.last_choice(), -1);
    EXPECT_FALSE(runtime.last_prediction().defined());
    p.sampler->restart();  // the new episode's call c sees the candidates of call c
    std::vector<int64_t> chosen;
    for (int c = 0; c < 10; ++c) {
      runtime.act({});
      chosen.push_back(runtime.last_choice());
    }
    // Had the runtime kept the old prediction, this would be the closest continuation.
    if (chosen[0] != (before + shift(3)) % kCandidates) ++not_continuation;
    // Calls 1..9 of the episode are argmin picks (the 10-call period restarts at the reset).
    for (int c = 1; c < 10; ++c) {
      EXPECT_EQ(chosen[c], (chosen[c - 1] + shift(c - 1)) % kCandidates)
          << "seed " << seed << ", episode call " << c;
    }
  }
  EXPECT_GT(not_continuation, 0);
}

TEST(CandidateSelectionOptions, OptionsOutsideTheirRangeNameTheOption) {
  auto message = [](CandidateSelectionOptions o) {
    try {
      o.check(kHorizon);
    } catch (const UserError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message(options()), "accepted");
  CandidateSelectionOptions o = options();
  o.candidates = 0;
  EXPECT_EQ(message(o), "candidates: expected an int >= 1, got 0");
  o = options();
  o.reset_every = 0;
  EXPECT_EQ(message(o), "reset_every: expected an int >= 1, got 0");
  o = options();
  o.nfe = 0;
  EXPECT_EQ(message(o), "nfe: expected an int >= 1, got 0");
  o = options();
  o.overlap_from = 9;
  EXPECT_EQ(message(o),
            "overlap: steps [overlap_from, overlap_from + overlap) = [9, 17) must lie inside the "
            "prediction horizon of 16 steps");
  o = options();
  o.execute = 16;
  EXPECT_EQ(message(o),
            "execute: steps [execute_from, execute_from + execute) = [1, 17) must lie inside the "
            "prediction horizon of 16 steps");
  // The runtime refuses them too, before the first call.
  ScriptedPolicy p;
  o = options();
  o.overlap = 0;
  EXPECT_THROW(CandidateSelectionRuntime(*p.policy, o, 1), UserError);
}

// Frobenius distance between previous[from, from + n) and candidate j's [0, n), by hand.
double overlap_distance(const std::vector<double>& prev, const std::vector<double>& cand, int64_t j,
                        int64_t steps, int64_t dim, int64_t from, int64_t n) {
  double sq = 0;
  for (int64_t s = 0; s < n; ++s) {
    for (int64_t d = 0; d < dim; ++d) {
      const double diff = prev[(from + s) * dim + d] - cand[(j * steps + s) * dim + d];
      sq += diff * diff;
    }
  }
  return std::sqrt(sq);
}

TEST(SelectByOverlap, IsTheArgminOfFrobeniusDistancesOnTheWindows) {
  Rng rng(11);
  int64_t nonzero_answers = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int64_t m = 2 + trial % 5, steps = 6, dim = 3;
    const int64_t from = trial % 3, n = 1 + trial % (steps - from);
    const Tensor previous = Tensor::uniform({steps, dim}, -1, 1, rng, DType::kFloat64);
    const Tensor candidates = Tensor::uniform({m, steps, dim}, -1, 1, rng, DType::kFloat64);
    const std::vector<double> prev = previous.to_vector(), cand = candidates.to_vector();
    int64_t expected = 0;
    double best = std::numeric_limits<double>::infinity();
    for (int64_t j = 0; j < m; ++j) {
      const double distance = overlap_distance(prev, cand, j, steps, dim, from, n);
      if (distance < best) {
        best = distance;
        expected = j;
      }
    }
    nonzero_answers += expected != 0;
    EXPECT_EQ(select_by_overlap(previous, candidates, from, n), expected)
        << "trial " << trial << ": m " << m << ", window [" << from << ", " << from + n << ")";
  }
  EXPECT_GT(nonzero_answers, 10);
}

TEST(SelectByOverlap, ComparesThePreviousTailWithTheCandidateHead) {
  // previous = steps 0..3 of value 0, 1, 2, 3 (one dim); window from 2, length 2: (2, 3).
  const Tensor previous = Tensor::from_vector({4, 1}, {0.0, 1.0, 2.0, 3.0});
  // Candidate 0 repeats the previous head (0, 1), candidate 1 its tail (2, 3) at its start,
  // candidate 2 the tail at its end.
  const Tensor candidates =
      Tensor::from_vector({3, 4, 1}, {0.0, 1.0, 9.0, 9.0, 2.0, 3.0, 9.0, 9.0, 9.0, 9.0, 2.0, 3.0});
  EXPECT_EQ(select_by_overlap(previous, candidates, /*overlap_from=*/2, /*overlap=*/2), 1);
  EXPECT_EQ(select_by_overlap(previous, candidates, /*overlap_from=*/0, /*overlap=*/2), 0);
}

}  // namespace
}  // namespace efflow
