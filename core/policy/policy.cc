#include "efflow/policy/policy.h"

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {
// Holds the normalisers under their keys ("action", observation names).
class NormalizerSet : public nn::Module {
 public:
  std::string type_name() const override { return "NormalizerSet"; }
  void add(const std::string& key, std::shared_ptr<Normalizer> n) { register_module(key, n); }
};

// Runs a call into a component (policy.h: every call is guarded).
template <class F>
decltype(auto) guarded(const std::string& label, const char* call, F&& f) {
  try {
    return std::forward<F>(f)();
  } catch (const UserError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw;
  } catch (...) {
    throw UserError(label + ": " + call + " failed: " + current_exception_text());
  }
}

bool is_scalar(const Tensor& t) { return t.defined() && t.numel() == 1; }

// A sampler's result must have the shape of its noise.
void check_sample(const Tensor& x, const Tensor& x0, const std::string& label) {
  if (x.defined() && x.shape() == x0.shape()) return;
  throw UserError(label + ": sample() returned " +
                  (x.defined() ? "shape " + shape_string(x.shape()) : std::string("nothing")) +
                  " for noise of shape " + shape_string(x0.shape()));
}
}  // namespace

PolicyNetwork::PolicyNetwork(std::shared_ptr<Encoder> encoder, std::shared_ptr<VelocityField> field,
                             const PolicyShapes& shapes)
    : encoder_(std::move(encoder)), field_(std::move(field)) {
  register_module("encoder", encoder_);
  register_module("field", field_);
  auto normalizers = std::make_shared<NormalizerSet>();
  action_normalizer_ = std::make_shared<Normalizer>(shapes.action_dim);
  normalizers->add("action", action_normalizer_);
  for (const auto& [key, spec] : shapes.observations) {
    if (spec.is_image) continue;
    auto n = std::make_shared<Normalizer>(shape_numel(spec.shape));
    normalizers->add(key, n);
    observation_normalizers_[key] = n;
  }
  register_module("normalizers", normalizers);
}

Normalizer* PolicyNetwork::observation_normalizer(const std::string& key) const {
  auto it = observation_normalizers_.find(key);
  return it == observation_normalizers_.end() ? nullptr : it->second.get();
}

Policy::Policy(PolicyComponents components, PolicyShapes shapes, Rng& rng)
    : components_(std::move(components)), shapes_(std::move(shapes)) {
  EFFLOW_CHECK(components_.encoder && components_.field && components_.objective &&
               components_.sampler)
      << "Policy: every component is required";
  // Components built by hand (tests) have no plugin label: their kind names them.
  for (auto [label, kind] : {std::pair{&components_.encoder_label, "encoder"},
                             {&components_.field_label, "velocity_field"},
                             {&components_.objective_label, "objective"},
                             {&components_.sampler_label, "sampler"}}) {
    if (label->empty()) *label = kind;
  }
  shapes_.time_embedding_scale = components_.objective->time_embedding_scale();
  shapes_.second_time = components_.objective->uses_second_time();
  const PolicyComponents& c = components_;
  guarded(c.encoder_label, "build()", [&] { c.encoder->build(shapes_, rng); });
  guarded(c.field_label, "build()",
          [&] { c.field->build(shapes_, c.encoder->condition_spec(), rng); });
  if (shapes_.second_time && !components_.field->accepts_second_time()) {
    throw UserError(
        "policy: the objective needs a field with a second time input (r), and the "
        "chosen velocity_field has none");
  }
  network_ = std::make_shared<PolicyNetwork>(components_.encoder, components_.field, shapes_);
  if (components_.prediction.target == PredictionTarget::kCleanAction) {
    if (!components_.objective->supports_clean_action_prediction()) {
      throw UserError("prediction: " + clean_action_requirement() + "; " +
                      components_.objective_label + " does not declare one");
    }
    velocity_ =
        std::make_shared<CleanActionVelocity>(components_.field, components_.prediction.clamp);
  } else {
    velocity_ = components_.field;
  }
}

void Policy::fit_normalizers(const TensorDict& observations, const Tensor& actions,
                             const NormalizationPlan& action_plan,
                             const std::map<std::string, NormalizationPlan>& observation_plans) {
  network_->action_normalizer().fit(actions, action_plan);
  for (const auto& [key, spec] : shapes_.observations) {
    Normalizer* n = network_->observation_normalizer(key);
    if (!n) continue;
    auto it = observations.find(key);
    EFFLOW_CHECK(it != observations.end()) << "fit_normalizers: missing observation " << key;
    auto plan = observation_plans.find(key);
    n->fit(reshape(it->second, {-1, n->dim()}), plan != observation_plans.end()
                                                    ? plan->second
                                                    : NormalizationPlan::from_layout(spec.layout));
  }
}

void Policy::normalize_observations(const TensorDict& observations, TensorDict& out) const {
  std::erase_if(out,
                [&](const auto& entry) { return !shapes_.observations.contains(entry.first); });
  for (const auto& [key, spec] : shapes_.observations) {
    auto it = observations.find(key);
    if (it == observations.end()) {
      throw UserError("policy: observation '" + key + "' is missing from the batch");
    }
    const Tensor& x = it->second;
    if (spec.is_image) {
      out[key] = x;  // the encoder scales images
      continue;
    }
    Normalizer* n = network_->observation_normalizer(key);
    Shape flat = {x.size(0), x.size(1), n->dim()};
    out[key] = reshape(n->normalize(reshape(x, flat)), x.shape());
  }
}

Tensor Policy::condition(const TensorDict& observations) const {
  if (network_->encoder().condition_spec().dim == 0) return Tensor();
  // One dict per thread, assigned in place: a dict built anew would copy its keys at every
  // decision of a deployed policy, and allocate those longer than a std::string holds inline.
  // Its tensors are released after the encoder, so it holds no activations between calls.
  thread_local TensorDict normalized;
  struct Release {
    TensorDict& dict;
    ~Release() {
      for (auto& entry : dict) entry.second = Tensor();
    }
  } release{normalized};
  normalize_observations(observations, normalized);
  return guarded(components_.encoder_label, "forward()",
                 [&] { return network_->encoder().forward(normalized); });
}

LossTerms Policy::loss(const TensorDict& observations, const Tensor& actions, Rng& rng,
                       const TrainingProgress& progress) const {
  const Tensor condition = this->condition(observations);
  const Tensor x1 = network_->action_normalizer().normalize(actions);
  const std::string& label = components_.objective_label;
  LossTerms loss = guarded(label, "loss()", [&] {
    return components_.objective->loss(*velocity_, x1, condition, rng, progress);
  });
  if (!is_scalar(loss.total)) {
    throw UserError(label + ": loss() returned " +
                    (loss.total.defined() ? "a total of shape " + shape_string(loss.total.shape())
                                          : std::string("no total")) +
                    "; expected a scalar");
  }
  for (const auto& [name, term] : loss.terms) {
    if (!is_scalar(term)) {
      throw UserError(
          label + ": loss() returned term '" + name + "' " +
          (term.defined() ? "of shape " + shape_string(term.shape()) : std::string("undefined")) +
          "; expected a scalar");
    }
  }
  return loss;
}

Tensor Policy::sample(const TensorDict& observations, int64_t batch, int nfe, int64_t candidates,
                      Rng& rng, SampleTrace* trace) const {
  NoGradGuard no_grad;
  for (const auto& [key, x] : observations) {
    EFFLOW_CHECK(x.size(0) == batch) << "Policy::sample: observation " << key << " has "
                                     << x.size(0) << " rows for batch " << batch;
  }
  Tensor condition = this->condition(observations);
  if (condition.defined() && candidates > 1) {
    // [B, Dc] -> [B * m, Dc], candidates of one observation adjacent.
    condition = reshape(expand(unsqueeze(condition, 1), {batch, candidates, condition.size(1)}),
                        {batch * candidates, condition.size(1)});
  }
  const Tensor x0 = Tensor::randn({batch * candidates, shapes_.horizon, shapes_.action_dim}, rng,
                                  network_->action_normalizer().scale().dtype());
  const Tensor x = guarded(components_.sampler_label, "sample()", [&] {
    return components_.sampler->sample(*velocity_, condition, x0, nfe, rng, trace);
  });
  check_sample(x, x0, components_.sampler_label);
  const Tensor actions = network_->action_normalizer().unnormalize(x);
  return reshape(actions, {batch, candidates, shapes_.horizon, shapes_.action_dim});
}

Policy Policy::with_sampler(std::shared_ptr<Sampler> sampler, std::string label) const {
  EFFLOW_CHECK(sampler) << "Policy::with_sampler: no sampler";
  Policy copy(*this);
  copy.components_.sampler = std::move(sampler);
  copy.components_.sampler_label = label.empty() ? "sampler" : std::move(label);
  return copy;
}

Tensor Policy::sample_from_noise(const TensorDict& observations, const Tensor& x0, int nfe,
                                 Rng& rng) const {
  NoGradGuard no_grad;
  EFFLOW_CHECK(x0.dim() == 3 && x0.size(1) == shapes_.horizon && x0.size(2) == shapes_.action_dim)
      << "Policy::sample_from_noise: noise " << shape_string(x0.shape());
  const Tensor condition = this->condition(observations);
  const Tensor x = guarded(components_.sampler_label, "sample()", [&] {
    return components_.sampler->sample(*velocity_, condition, x0, nfe, rng);
  });
  check_sample(x, x0, components_.sampler_label);
  return network_->action_normalizer().unnormalize(x);
}

}  // namespace efflow
