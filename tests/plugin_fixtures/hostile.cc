// Libraries whose own code fails, for the loader's and the factory's error paths. Built three
// ways: by default test_widget components whose factories throw (a std::exception, bad_alloc,
// a foreign exception) or return null, one with a bounded size parameter, an objective whose
// factory throws and objectives whose loss() breaks its contract (for `efflow train`); with
// BOGUS_KIND a component of a kind no interface defines; with THROWING_DESCRIPTOR an entry
// point that throws while building its entries.
#include <new>
#include <stdexcept>

#include "efflow/policy/objective.h"
#include "efflow/registry/plugin_abi.h"
#include "test_widget.h"

namespace {

using efflow::Params;
using efflow::ParamType;
using efflow::testing::TestWidget;

struct Identity : TestWidget {
  double apply(double x) const override { return x; }
  std::string label() const override { return "identity"; }
};

#if defined(BOGUS_KIND)
struct Bogus {
  static constexpr const char* kKind = "bogus_kind";
  virtual ~Bogus() = default;
};
struct Thing : Bogus {};
#elif defined(THROWING_DESCRIPTOR)
std::vector<efflow::ParamSpec> exploding_params() {
  throw std::runtime_error("descriptor exploded while declaring parameters");
}
#else
struct NotAStdException {};

// Objectives whose loss() breaks its contract, for the guard around every call into a policy
// component (policy.h): it throws, returns no total, or returns a total that is not a scalar.
enum class LossFault { kThrows, kNoTotal, kVectorTotal };
template <LossFault kFault>
struct BrokenObjective : efflow::Objective {
  efflow::LossTerms loss(const efflow::VelocityField&, const efflow::Tensor& x1,
                         const efflow::Tensor&, efflow::Rng&,
                         const efflow::TrainingProgress&) const override {
    if (kFault == LossFault::kThrows) throw std::runtime_error("loss exploded");
    efflow::LossTerms terms;
    if (kFault == LossFault::kVectorTotal) terms.total = efflow::Tensor::zeros({3});
    (void)x1;
    return terms;
  }
  std::string default_sampler() const override { return "euler"; }
};
#endif

}  // namespace

#if defined(BOGUS_KIND)
EFFLOW_PLUGIN_LIBRARY("bogus_kind_widgets", "0.0.1",
                      efflow::plugin_entry<TestWidget>("fine", "a well-formed widget", {},
                                                       [](const Params&) {
                                                         return new Identity();
                                                       }),
                      efflow::plugin_entry<Bogus>("thing", "of a kind nothing uses", {},
                                                  [](const Params&) { return new Thing(); }))
#elif defined(THROWING_DESCRIPTOR)
EFFLOW_PLUGIN_LIBRARY("throwing_descriptor", "0.0.1",
                      efflow::plugin_entry<TestWidget>("never", "its parameters throw",
                                                       exploding_params(), [](const Params&) {
                                                         return new Identity();
                                                       }))
#else
EFFLOW_PLUGIN_LIBRARY(
    "hostile_widgets", "0.0.1",
    efflow::plugin_entry<TestWidget>("thrower", "its factory throws a std::runtime_error", {},
                                     [](const Params&) -> TestWidget* {
                                       throw std::runtime_error("boom");
                                     }),
    efflow::plugin_entry<TestWidget>("hog", "its factory runs out of memory", {},
                                     [](const Params&) -> TestWidget* { throw std::bad_alloc(); }),
    efflow::plugin_entry<TestWidget>("alien", "its factory throws a non-std exception", {},
                                     [](const Params&) -> TestWidget* {
                                       throw NotAStdException();
                                     }),
    efflow::plugin_entry<TestWidget>("nothing", "its factory returns null", {},
                                     [](const Params&) -> TestWidget* { return nullptr; }),
    efflow::plugin_entry<efflow::Objective>("throwing", "an objective whose factory throws", {},
                                            [](const Params&) -> efflow::Objective* {
                                              throw std::runtime_error("boom");
                                            }),
    efflow::plugin_entry<efflow::Objective>("loss_throws", "an objective whose loss() throws", {},
                                            [](const Params&) {
                                              return new BrokenObjective<LossFault::kThrows>();
                                            }),
    efflow::plugin_entry<efflow::Objective>("loss_without_total",
                                            "an objective whose loss() returns no total", {},
                                            [](const Params&) {
                                              return new BrokenObjective<LossFault::kNoTotal>();
                                            }),
    efflow::plugin_entry<efflow::Objective>("loss_vector_total",
                                            "an objective whose loss() total has 3 elements", {},
                                            [](const Params&) {
                                              return new BrokenObjective<LossFault::kVectorTotal>();
                                            }),
    efflow::plugin_entry<TestWidget>("sized", "a size with an upper bound",
                                     {{"width", ParamType::kInt, int64_t{64}, "a layer width",
                                       efflow::ParamDomain::between(1, 65536)}},
                                     [](const Params&) { return new Identity(); }))
#endif
