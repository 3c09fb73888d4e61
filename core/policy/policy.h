// Policy = encoder + velocity field + objective + sampler + normalisers. Training calls loss();
// inference calls sample() (optionally several candidates per observation in one batched
// field call). The temporal-consistency runtime on top is candidate_selection.h.
//
// Inputs are raw (unnormalised) observations [B, To, ...] and actions [B, Tp, Da]; the policy
// normalises them with normalisers fitted on the training data, and un-normalises its samples.
#pragma once

#include <map>
#include <memory>
#include <string>

#include "efflow/policy/encoder.h"
#include "efflow/policy/normalizer.h"
#include "efflow/policy/objective.h"
#include "efflow/policy/prediction.h"
#include "efflow/policy/sampler.h"

namespace efflow {

// The trainable part as one module tree: "encoder.*", "field.*", "normalizers.*" (buffers), so
// that optimisers, EMA and checkpoints see every tensor by a stable name.
class EFFLOW_EXPORT PolicyNetwork : public nn::Module {
 public:
  PolicyNetwork(std::shared_ptr<Encoder> encoder, std::shared_ptr<VelocityField> field,
                const PolicyShapes& shapes);
  std::string type_name() const override { return "PolicyNetwork"; }
  Encoder& encoder() const { return *encoder_; }
  VelocityField& field() const { return *field_; }
  Normalizer& action_normalizer() const { return *action_normalizer_; }
  // Normaliser of a low-dim observation key; nullptr for images (scaled to [0, 1] instead).
  Normalizer* observation_normalizer(const std::string& key) const;

 private:
  std::shared_ptr<Encoder> encoder_;
  std::shared_ptr<VelocityField> field_;
  std::shared_ptr<Normalizer> action_normalizer_;
  std::map<std::string, std::shared_ptr<Normalizer>> observation_normalizers_;
};

struct PolicyComponents {
  std::shared_ptr<Encoder> encoder;
  std::shared_ptr<VelocityField> field;
  std::shared_ptr<Objective> objective;
  std::shared_ptr<Sampler> sampler;
  // What the field's network predicts (prediction.h); the objective must support it.
  FieldPrediction prediction;
  // Who each one is, for errors raised in its code ("plugin objective/fabo (library ...)",
  // PluginComponent::label()); empty: its kind alone.
  std::string encoder_label, field_label, objective_label, sampler_label;
};

// Every call into a component (build, forward, loss, sample) is guarded: the components are
// plugins, outside efflow, so an exception other than UserError or std::bad_alloc that escapes
// one (a bug, a failed check of efflow's own code it called wrongly) becomes a UserError naming
// the component and the call, and loss() must return a defined one-element total and one-element
// terms (a NaN total is the trainer's to report: training diverged). std::bad_alloc passes
// unchanged: it is almost always a size from the config.
class EFFLOW_EXPORT Policy {
 public:
  // Completes `shapes` with what the objective implies (time scale, second time), builds the
  // encoder and the field, and allocates the normalisers (identity until fit_normalizers()).
  // A clean-action prediction with an objective that does not support it is a UserError
  // starting "prediction:".
  Policy(PolicyComponents components, PolicyShapes shapes, Rng& rng);

  // actions [N, Tp, Da] and observations [N, To, ...] of the training set. Observation keys
  // without a plan in `observation_plans` use NormalizationPlan::from_layout of their layout.
  void fit_normalizers(const TensorDict& observations, const Tensor& actions,
                       const NormalizationPlan& action_plan,
                       const std::map<std::string, NormalizationPlan>& observation_plans = {});

  LossTerms loss(const TensorDict& observations, const Tensor& actions, Rng& rng,
                 const TrainingProgress& progress = {}) const;
  // `candidates` samples for each of the `batch` observation rows in one field call:
  // [batch, candidates, Tp, Da] in raw units. Unconditional tasks pass no observations.
  // Runs without gradient recording.
  Tensor sample(const TensorDict& observations, int64_t batch, int nfe, int64_t candidates,
                Rng& rng, SampleTrace* trace = nullptr) const;
  // As sample() with candidates = 1, from the given prior noise x0 [batch, Tp, Da] in the
  // normalised action space (equivariance checks turn the noise with the scene). Returns
  // [batch, Tp, Da] in raw units.
  Tensor sample_from_noise(const TensorDict& observations, const Tensor& x0, int nfe,
                           Rng& rng) const;
  // The encoder's condition [B, Dc], or undefined when the encoder produces none (Dc = 0).
  Tensor condition(const TensorDict& observations) const;

  const PolicyShapes& shapes() const { return shapes_; }
  PolicyNetwork& network() const { return *network_; }
  const Objective& objective() const { return *components_.objective; }
  // The velocity the objective trains and the sampler integrates: the field itself, or the field
  // read as a clean-action prediction (prediction.h).
  const VelocityField& velocity() const { return *velocity_; }
  const FieldPrediction& prediction() const { return components_.prediction; }
  const Sampler& sampler() const { return *components_.sampler; }
  // The same policy (network, normalisers and objective shared, not copied) sampled by
  // `sampler`: a DDPM-trained policy evaluated with DDIM, for instance.
  Policy with_sampler(std::shared_ptr<Sampler> sampler, std::string label = "") const;

 private:
  // The normalised observations into `out`, assigned in place when it holds their keys.
  void normalize_observations(const TensorDict& observations, TensorDict& out) const;

  PolicyComponents components_;
  PolicyShapes shapes_;
  std::shared_ptr<PolicyNetwork> network_;
  std::shared_ptr<const VelocityField> velocity_;
};

}  // namespace efflow
