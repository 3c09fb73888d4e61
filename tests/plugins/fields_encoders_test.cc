// The velocity-field plugins (mlp, unet1d, equi_unet1d) and the encoder plugins (state_mlp,
// state_equi, image_cnn, image_equi), loaded through the registry as a policy loads them: shapes,
// gradients, equivariance of the equivariant pair (and its absence in the plain fields), the
// second time input, and the errors for bad parameters.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "../support/user_error.h"
#include "efflow/equi/field_type.h"
#include "efflow/equi/image_rotation.h"
#include "efflow/nn/conditional_unet1d.h"
#include "efflow/policy/encoder.h"
#include "efflow/policy/objective.h"
#include "efflow/policy/velocity_field.h"
#include "efflow/registry/registry.h"
#include "efflow/sim/toy_task.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

using Given = std::map<std::string, ParamValue>;

constexpr int64_t kBatch = 2;
constexpr int kOrder = 8;

// A small robot-like task: the action is (x, z, y) with (x, y) rotating (indices 0 and 2, so
// that the layout's permutation matters) and z invariant; two low-dim observations and an
// image the state encoders must skip.
PolicyShapes test_shapes(bool second_time = false) {
  PolicyShapes s;
  s.action_dim = 3;
  s.horizon = 8;
  s.obs_horizon = 2;
  s.action_layout = PlanarLayout{{{0, 2}}, {1}};
  s.observations["eef"] = ObservationSpec{{3}, PlanarLayout{{{0, 1}}, {2}}, false};
  s.observations["goal_dir"] = ObservationSpec{{2}, PlanarLayout::planar2(), false};
  s.observations["camera"] = ObservationSpec{{3, 8, 8}, PlanarLayout{}, true};
  s.second_time = second_time;
  return s;
}

TensorDict test_observations(const PolicyShapes& shapes, Rng& rng) {
  TensorDict obs;
  for (const auto& [key, spec] : shapes.observations) {
    Shape shape = {kBatch, shapes.obs_horizon};
    shape.insert(shape.end(), spec.shape.begin(), spec.shape.end());
    obs[key] = Tensor::randn(shape, rng);
  }
  return obs;
}

// Rotation by g of C_8 of every low-dim observation (vectors turn, scalars stay).
TensorDict rotate_observations(const PolicyShapes& shapes, const TensorDict& obs, double angle) {
  TensorDict out = obs;
  for (const auto& [key, spec] : shapes.observations) {
    if (!spec.is_image) out[key] = rotate_planar(obs.at(key), spec.layout, angle);
  }
  return out;
}

Given small_field_params(const std::string& name) {
  if (name == "mlp")
    return {{"hidden_dims", std::vector<int64_t>{32, 32}}, {"time_embed_dim", int64_t{8}}};
  Given p = {{"down_dims", std::vector<int64_t>{16, 32}},
             {"kernel_size", int64_t{3}},
             {"diffusion_step_embed_dim", int64_t{8}}};
  if (name == "equi_unet1d") {
    p["group_order"] = int64_t{kOrder};
    p["action_embed_fields"] = int64_t{4};
  }
  return p;
}

Given small_encoder_params(const std::string& name) {
  if (name == "state_equi") {
    return {{"group_order", int64_t{kOrder}},
            {"hidden_fields", int64_t{4}},
            {"out_fields", int64_t{2}},
            {"layers", int64_t{2}}};
  }
  return {};
}

// An encoder and a field built for `shapes`, as Policy builds them.
struct Pair {
  std::shared_ptr<Encoder> encoder;
  std::shared_ptr<VelocityField> field;

  Tensor forward(const TensorDict& obs, const Tensor& x, const Tensor& t,
                 const Tensor& r = Tensor()) const {
    return field->forward(x, t, encoder->forward(obs), r);
  }
};

Pair make_pair(const std::string& encoder_name, const std::string& field_name,
               const PolicyShapes& shapes, uint64_t seed = 7, Given encoder_params = {},
               Given field_params = {}) {
  Registry& registry = Registry::global();
  if (encoder_params.empty()) encoder_params = small_encoder_params(encoder_name);
  if (field_params.empty()) field_params = small_field_params(field_name);
  Pair p;
  p.encoder = registry.create<Encoder>(encoder_name, encoder_params, "test.encoder");
  p.field = registry.create<VelocityField>(field_name, field_params, "test.velocity_field");
  Rng rng(seed);
  p.encoder->build(shapes, rng);
  p.field->build(shapes, p.encoder->condition_spec(), rng);
  return p;
}

double relative_error(const Tensor& a, const Tensor& b) {
  const std::vector<double> va = a.to_vector(), vb = b.to_vector();
  EXPECT_EQ(va.size(), vb.size());
  double num = 0, den = 0;
  for (size_t i = 0; i < va.size(); ++i) {
    num += (va[i] - vb[i]) * (va[i] - vb[i]);
    den += vb[i] * vb[i];
  }
  return std::sqrt(num / den);
}

double max_abs_difference(const Tensor& a, const Tensor& b) {
  const std::vector<double> va = a.to_vector(), vb = b.to_vector();
  double m = 0;
  for (size_t i = 0; i < va.size(); ++i) m = std::max(m, std::abs(va[i] - vb[i]));
  return m;
}

// Worst relative error over C_8 of  f(g.o, g.x) vs g.f(o, x).
double worst_equivariance_error(const Pair& pair, const PolicyShapes& shapes, bool with_r) {
  Rng rng(11);
  const TensorDict obs = test_observations(shapes, rng);
  const Tensor x = Tensor::randn({kBatch, shapes.horizon, shapes.action_dim}, rng);
  const Tensor t = Tensor::from_vector({kBatch}, {0.3, 0.8});
  const Tensor r = with_r ? Tensor::from_vector({kBatch}, {0.1, 0.5}) : Tensor();
  NoGradGuard no_grad;
  const Tensor out = pair.forward(obs, x, t, r);
  double worst = 0;
  for (int g = 0; g < kOrder; ++g) {
    const double angle = 2.0 * std::numbers::pi * g / kOrder;
    const Tensor rotated_out = pair.forward(rotate_observations(shapes, obs, angle),
                                            rotate_planar(x, shapes.action_layout, angle), t, r);
    worst = std::max(worst,
                     relative_error(rotated_out, rotate_planar(out, shapes.action_layout, angle)));
  }
  return worst;
}

using test_support::user_error;

const std::vector<std::pair<std::string, std::string>> kPairs = {
    {"state_mlp", "mlp"}, {"state_mlp", "unet1d"}, {"state_equi", "equi_unet1d"}};

TEST(FieldsEncoders, AllFivePluginsAreRegistered) {
  Registry& registry = Registry::global();
  for (const char* name : {"mlp", "unet1d", "equi_unet1d"})
    EXPECT_TRUE(registry.has(VelocityField::kKind, name)) << name;
  for (const char* name : {"state_mlp", "state_equi"})
    EXPECT_TRUE(registry.has(Encoder::kKind, name)) << name;
}

TEST(FieldsEncoders, OutputShapes) {
  const PolicyShapes shapes = test_shapes();
  Rng rng(1);
  const TensorDict obs = test_observations(shapes, rng);
  const Tensor x = Tensor::randn({kBatch, shapes.horizon, shapes.action_dim}, rng);
  const Tensor t = Tensor::from_vector({kBatch}, {0.2, 0.9});
  for (const auto& [encoder_name, field_name] : kPairs) {
    SCOPED_TRACE(encoder_name + " + " + field_name);
    Pair pair = make_pair(encoder_name, field_name, shapes);
    const Tensor cond = pair.encoder->forward(obs);
    EXPECT_EQ(cond.shape(), (Shape{kBatch, pair.encoder->condition_spec().dim}));
    EXPECT_EQ(pair.field->forward(x, t, cond).shape(),
              (Shape{kBatch, shapes.horizon, shapes.action_dim}));
    // One time value for the whole batch broadcasts, as the samplers may pass it.
    EXPECT_EQ(pair.field->forward(x, Tensor::from_vector({1}, {0.5}), cond).shape(),
              (Shape{kBatch, shapes.horizon, shapes.action_dim}));
  }
  // Condition sizes: state_mlp without MLP = To * (3 + 2); state_equi = out_fields * N.
  EXPECT_EQ(make_pair("state_mlp", "mlp", shapes).encoder->condition_spec().dim, 2 * 5);
  const ConditionSpec equi =
      make_pair("state_equi", "equi_unet1d", shapes).encoder->condition_spec();
  EXPECT_EQ(equi.dim, 2 * kOrder);
  EXPECT_EQ(equi.group_order, kOrder);
  Pair with_mlp =
      make_pair("state_mlp", "mlp", shapes, 7,
                {{"hidden_dims", std::vector<int64_t>{16}}, {"output_dim", int64_t{12}}});
  EXPECT_EQ(with_mlp.encoder->condition_spec().dim, 12);
  EXPECT_EQ(with_mlp.encoder->forward(obs).shape(), (Shape{kBatch, 12}));
  Pair one_key =
      make_pair("state_mlp", "mlp", shapes, 7, {{"keys", std::vector<std::string>{"goal_dir"}}});
  EXPECT_EQ(one_key.encoder->condition_spec().dim, 2 * 2);
  // The identity encoder's condition is the flattened history, key by key within each step.
  const Tensor flat = one_key.encoder->forward(obs);
  EXPECT_EQ(max_abs_difference(flat, reshape(obs.at("goal_dir"), {kBatch, 4})), 0.0);
}

TEST(FieldsEncoders, GradientsReachEveryParameter) {
  for (bool second_time : {false, true}) {
    const PolicyShapes shapes = test_shapes(second_time);
    Rng rng(2);
    const TensorDict obs = test_observations(shapes, rng);
    const Tensor x = Tensor::randn({kBatch, shapes.horizon, shapes.action_dim}, rng);
    const Tensor t = Tensor::from_vector({kBatch}, {0.2, 0.9});
    const Tensor r = second_time ? Tensor::from_vector({kBatch}, {0.1, 0.4}) : Tensor();
    for (const auto& [encoder_name, field_name] : kPairs) {
      SCOPED_TRACE(encoder_name + " + " + field_name + (second_time ? " with r" : ""));
      Given encoder_params = small_encoder_params(encoder_name);
      if (encoder_name == "state_mlp") {
        encoder_params = {{"hidden_dims", std::vector<int64_t>{16}}, {"output_dim", int64_t{8}}};
      }
      Pair pair = make_pair(encoder_name, field_name, shapes, 3, encoder_params);
      sum(square(pair.forward(obs, x, t, r))).backward();
      int64_t checked = 0;
      for (const nn::Module* m : {static_cast<const nn::Module*>(pair.encoder.get()),
                                  static_cast<const nn::Module*>(pair.field.get())}) {
        for (const auto& [name, p] : m->named_parameters()) {
          ASSERT_TRUE(p.grad().defined()) << name;
          double total = 0;
          for (double v : p.grad().to_vector()) {
            ASSERT_TRUE(std::isfinite(v)) << name;
            total += std::abs(v);
          }
          EXPECT_GT(total, 0.0) << name;
          ++checked;
        }
      }
      EXPECT_GT(checked, 4);
      if (second_time) {
        bool has_r_embedding = false;
        for (const auto& [name, p] : pair.field->named_parameters())
          has_r_embedding |= name.rfind("second_time_embedding.", 0) == 0;
        EXPECT_TRUE(has_r_embedding);
      }
    }
  }
}

// Directional derivative of `loss` along a random direction d over every parameter: the
// analytic gradient's <g, d> against the 4-point central difference of loss(theta + s d). One
// direction covers all parameters at once (a wrong gradient anywhere moves <g, d> with
// probability 1), where an entry-by-entry gradcheck of a whole UNet would take minutes.
double directional_gradient_error(const std::function<Tensor()>& loss,
                                  const std::vector<Tensor>& parameters, uint64_t seed) {
  for (Tensor p : parameters) p.zero_grad();
  loss().backward();
  Rng rng(seed);
  std::vector<std::vector<double>> direction;
  double analytic = 0;
  for (const Tensor& p : parameters) {
    std::vector<double> d(p.numel());
    const std::vector<double> g = p.grad().to_vector();
    for (size_t i = 0; i < d.size(); ++i) {
      d[i] = rng.normal();
      analytic += g[i] * d[i];
    }
    direction.push_back(std::move(d));
  }
  auto loss_at = [&](double s) {
    std::vector<std::vector<double>> saved;
    for (size_t k = 0; k < parameters.size(); ++k) {
      Tensor p = parameters[k];
      saved.push_back(p.to_vector());
      double* v = p.data<double>();
      for (int64_t i = 0; i < p.numel(); ++i) v[i] += s * direction[k][i];
    }
    NoGradGuard no_grad;
    const double value = loss().item();
    for (size_t k = 0; k < parameters.size(); ++k) {
      Tensor p = parameters[k];
      std::copy(saved[k].begin(), saved[k].end(), p.data<double>());
    }
    return value;
  };
  const double h = 1e-5;
  const double numeric =
      (-loss_at(2 * h) + 8 * loss_at(h) - 8 * loss_at(-h) + loss_at(-2 * h)) / (12 * h);
  for (Tensor p : parameters) p.zero_grad();
  return std::abs(analytic - numeric) / std::max({std::abs(analytic), std::abs(numeric), 1e-3});
}

// The two-pass objectives (FABO evaluates the field at t and at r = t + dt, consistency FM
// likewise, both calls attached) through each real encoder + field pair, in float64: a layer
// that kept state between the two calls of one step (a cached activation or expanded weight
// from the wrong call) would pass the linear-field gradchecks of objectives_test and fail here.
TEST(FieldsEncoders, TwoPassObjectivesHaveExactGradientsThroughEveryPair) {
  const PolicyShapes shapes = test_shapes();
  Rng data_rng(9);
  TensorDict obs = test_observations(shapes, data_rng);
  for (auto& [key, value] : obs) value = value.to(DType::kFloat64);
  const Tensor x1 =
      Tensor::randn({kBatch, shapes.horizon, shapes.action_dim}, data_rng, DType::kFloat64);
  for (const char* objective_name : {"fabo", "consistency_fm", "cfm"}) {
    const auto objective = Registry::global().create<Objective>(objective_name, Given{},
                                                                std::string("test.objective"));
    for (const auto& [encoder_name, field_name] : kPairs) {
      SCOPED_TRACE(std::string(objective_name) + ": " + encoder_name + " + " + field_name);
      Pair pair = make_pair(encoder_name, field_name, shapes, 3);
      pair.encoder->to(DType::kFloat64);
      pair.field->to(DType::kFloat64);
      std::vector<Tensor> parameters = pair.encoder->parameters();
      for (const Tensor& p : pair.field->parameters()) parameters.push_back(p);
      const auto loss = [&] {
        Rng rng(21);  // the same x0 and t at every evaluation
        return objective->loss(*pair.field, x1, pair.encoder->forward(obs), rng, {}).total;
      };
      for (uint64_t direction : {1, 2, 3})
        EXPECT_LT(directional_gradient_error(loss, parameters, direction), 1e-6) << direction;
    }
  }
  // The check can fail: consistency FM with v_r detached follows a gradient that is not the
  // gradient of its loss.
  const auto detached = Registry::global().create<Objective>(
      "consistency_fm", Given{{"detach_r", true}}, std::string("test.objective"));
  Pair pair = make_pair("state_equi", "equi_unet1d", shapes, 3);
  pair.encoder->to(DType::kFloat64);
  pair.field->to(DType::kFloat64);
  std::vector<Tensor> parameters = pair.encoder->parameters();
  for (const Tensor& p : pair.field->parameters()) parameters.push_back(p);
  const auto loss = [&] {
    Rng rng(21);
    return detached->loss(*pair.field, x1, pair.encoder->forward(obs), rng, {}).total;
  };
  EXPECT_GT(directional_gradient_error(loss, parameters, 1), 1e-3);
}

TEST(FieldsEncoders, EquivariantPairIsEquivariantOverC8) {
  for (bool second_time : {false, true}) {
    const PolicyShapes shapes = test_shapes(second_time);
    Pair pair = make_pair("state_equi", "equi_unet1d", shapes);
    const double error = worst_equivariance_error(pair, shapes, second_time);
    std::cout << "equi_unet1d + state_equi" << (second_time ? " (with r)" : "")
              << ": worst relative equivariance error over C8 = " << error << "\n";
    RecordProperty(second_time ? "equivariance_error_with_r" : "equivariance_error",
                   std::to_string(error));
    EXPECT_LE(error, 1e-5);
  }
}

TEST(FieldsEncoders, StateEquiOutputIsRegularFieldsOfC8) {
  // The condition layout the fields rely on: g permutes each regular field's N components
  // (core/equi's FieldType::regular, field-major).
  const PolicyShapes shapes = test_shapes();
  Pair pair = make_pair("state_equi", "equi_unet1d", shapes);
  Rng rng(5);
  const TensorDict obs = test_observations(shapes, rng);
  NoGradGuard no_grad;
  const Tensor cond = pair.encoder->forward(obs);
  const equi::FieldType type = equi::FieldType::regular(equi::CyclicGroup(kOrder), 2);
  for (int g = 0; g < kOrder; ++g) {
    const double angle = 2.0 * std::numbers::pi * g / kOrder;
    const Tensor rotated = pair.encoder->forward(rotate_observations(shapes, obs, angle));
    EXPECT_LE(relative_error(rotated, equi::act_on_channels(cond, type, g, -1)), 1e-5) << g;
  }
}

TEST(FieldsEncoders, PlainFieldsAreNotEquivariant) {
  const PolicyShapes shapes = test_shapes();
  for (const char* field : {"mlp", "unet1d"}) {
    Pair pair = make_pair("state_mlp", field, shapes);
    const double error = worst_equivariance_error(pair, shapes, false);
    EXPECT_GT(error, 1e-2) << field << " looks equivariant: the equivariance test cannot fail";
  }
}

TEST(FieldsEncoders, SecondTimeChangesTheOutput) {
  const PolicyShapes shapes = test_shapes(/*second_time=*/true);
  Rng rng(4);
  const TensorDict obs = test_observations(shapes, rng);
  const Tensor x = Tensor::randn({kBatch, shapes.horizon, shapes.action_dim}, rng);
  const Tensor t = Tensor::from_vector({kBatch}, {0.6, 0.9});
  NoGradGuard no_grad;
  for (const auto& [encoder_name, field_name] : kPairs) {
    SCOPED_TRACE(field_name);
    Pair pair = make_pair(encoder_name, field_name, shapes);
    EXPECT_TRUE(pair.field->accepts_second_time());
    const Tensor a = pair.forward(obs, x, t, Tensor::from_vector({kBatch}, {0.1, 0.2}));
    const Tensor b = pair.forward(obs, x, t, Tensor::from_vector({kBatch}, {0.5, 0.7}));
    const Tensor a_again = pair.forward(obs, x, t, Tensor::from_vector({kBatch}, {0.1, 0.2}));
    EXPECT_GT(max_abs_difference(a, b), 1e-4);
    EXPECT_EQ(max_abs_difference(a, a_again), 0.0);
    // Built with a second time, a call without r is a bug in the objective.
    EXPECT_THROW(pair.forward(obs, x, t), InternalError);
  }
  // Built without one, r is refused.
  const PolicyShapes plain = test_shapes(false);
  for (const auto& [encoder_name, field_name] : kPairs) {
    Pair pair = make_pair(encoder_name, field_name, plain);
    EXPECT_THROW(pair.forward(obs, x, t, t), InternalError) << field_name;
  }
}

TEST(FieldsEncoders, UnconditionalTaskHasNoCondition) {
  PolicyShapes shapes = test_shapes();
  shapes.observations.clear();
  shapes.action_layout = PlanarLayout::planar_sequence(1).concat(PlanarLayout{{}, {0}});
  Rng rng(6);
  const Tensor x = Tensor::randn({kBatch, shapes.horizon, shapes.action_dim}, rng);
  const Tensor t = Tensor::from_vector({kBatch}, {0.2, 0.9});
  for (const char* field : {"mlp", "unet1d", "equi_unet1d"}) {
    Pair pair = make_pair("state_mlp", field, shapes);
    EXPECT_EQ(pair.encoder->condition_spec().dim, 0);
    const Tensor cond = pair.encoder->forward({});
    EXPECT_FALSE(cond.defined());
    EXPECT_EQ(pair.field->forward(x, t, cond).shape(),
              (Shape{kBatch, shapes.horizon, shapes.action_dim}))
        << field;
  }
}

TEST(FieldsEncoders, BadParametersNameTheKey) {
  const PolicyShapes shapes = test_shapes();
  // Group mismatch between encoder and field: both orders named.
  std::string message = user_error([&] {
    make_pair(
        "state_equi", "equi_unet1d", shapes, 7,
        {{"group_order", int64_t{4}}, {"hidden_fields", int64_t{2}}, {"out_fields", int64_t{2}}});
  });
  EXPECT_NE(message.find("group_order"), std::string::npos) << message;
  EXPECT_NE(message.find("8"), std::string::npos) << message;
  EXPECT_NE(message.find("4"), std::string::npos) << message;
  // A plain condition for the equivariant field.
  message = user_error([&] { make_pair("state_mlp", "equi_unet1d", shapes); });
  EXPECT_NE(message.find("group_order"), std::string::npos) << message;
  EXPECT_NE(message.find("state_equi"), std::string::npos) << message;
  // Unknown observation key: named, with the available ones.
  message = user_error([&] {
    make_pair("state_mlp", "mlp", shapes, 7, {{"keys", std::vector<std::string>{"nope"}}});
  });
  EXPECT_NE(message.find("keys"), std::string::npos) << message;
  EXPECT_NE(message.find("nope"), std::string::npos) << message;
  EXPECT_NE(message.find("eef, goal_dir"), std::string::npos) << message;
  message = user_error([&] {
    make_pair("state_equi", "equi_unet1d", shapes, 7,
              {{"keys", std::vector<std::string>{"camera"}}});
  });
  EXPECT_NE(message.find("camera"), std::string::npos) << message;
  // Bad values and unknown keys, at creation.
  message = user_error([&] {
    make_pair("state_mlp", "mlp", shapes, 7, {}, {{"hidden_dims", std::vector<int64_t>{0}}});
  });
  EXPECT_NE(message.find("hidden_dims"), std::string::npos) << message;
  message = user_error([&] {
    make_pair("state_mlp", "mlp", shapes, 7, {}, {{"hidden_dimz", std::vector<int64_t>{8}}});
  });
  EXPECT_NE(message.find("hidden_dimz"), std::string::npos) << message;
  message = user_error([&] {
    make_pair("state_equi", "equi_unet1d", shapes, 7, {},
              {{"group_order", int64_t{8}}, {"action_embed_fields", int64_t{0}}});
  });
  EXPECT_NE(message.find("action_embed_fields"), std::string::npos) << message;
  // A horizon the UNet cannot halve often enough.
  message = user_error([&] {
    make_pair("state_mlp", "unet1d", shapes, 7, {},
              {{"down_dims", std::vector<int64_t>{8, 8, 8, 8, 8}}});
  });
  EXPECT_NE(message.find("horizon"), std::string::npos) << message;
  EXPECT_NE(message.find("down_dims"), std::string::npos) << message;
  // The equivariant pieces need to know how things rotate.
  PolicyShapes no_action_layout = shapes;
  no_action_layout.action_layout = PlanarLayout{};
  message = user_error([&] { make_pair("state_equi", "equi_unet1d", no_action_layout); });
  EXPECT_NE(message.find("layout"), std::string::npos) << message;
  PolicyShapes no_obs_layout = shapes;
  no_obs_layout.observations["eef"].layout = PlanarLayout{};
  message = user_error([&] { make_pair("state_equi", "equi_unet1d", no_obs_layout); });
  EXPECT_NE(message.find("eef"), std::string::npos) << message;
}

TEST(FieldsEncoders, UnetTimeEmbeddingSplitMatchesForward) {
  // core/nn's forward(s, t, c) == forward_with_time_embedding(s, time_embedding(t), c), also
  // for one timestep broadcast over the batch (what the unet fields rely on).
  Rng rng(8);
  nn::ConditionalUnet1DOptions o;
  o.input_dim = 3;
  o.global_cond_dim = 4;
  o.diffusion_step_embed_dim = 8;
  o.down_dims = {16, 32};
  o.kernel_size = 3;
  nn::ConditionalUnet1D unet(o, rng);
  const Tensor s = Tensor::randn({kBatch, 8, 3}, rng);
  const Tensor c = Tensor::randn({kBatch, 4}, rng);
  NoGradGuard no_grad;
  for (const Tensor& t : {Tensor::from_vector({kBatch}, {3.0, 40.0}), Tensor::scalar(12.0)}) {
    const Tensor direct = unet.forward(s, t, c);
    const Tensor split = unet.forward_with_time_embedding(s, unet.time_embedding(t), c);
    EXPECT_EQ(max_abs_difference(direct, split), 0.0);
  }
  EXPECT_EQ(unet.time_embedding(Tensor::scalar(1.0)).shape(), (Shape{1, 8}));
}

}  // namespace
}  // namespace efflow

namespace efflow {
namespace {

// The image encoders: a rotating camera ("bird", square), an eye-in-hand camera ("hand") and
// the two low-dim keys of test_shapes().
PolicyShapes image_shapes() {
  PolicyShapes s = test_shapes();
  s.observations.erase("camera");
  s.observations["bird"] = ObservationSpec{{3, 20, 20}, PlanarLayout{}, true};
  s.observations["hand"] = ObservationSpec{{3, 32, 32}, PlanarLayout{}, true};
  return s;
}

Given small_image_equi_params() {
  return {{"rotating_camera", std::string("bird")},
          {"plain_cameras", std::vector<std::string>{"hand"}},
          {"stage_fields", std::vector<int64_t>{2, 2}},
          {"blocks_per_stage", int64_t{1}},
          {"trunk_out_fields", int64_t{2}},
          {"plain_base_width", int64_t{4}},
          {"plain_channels_per_group", int64_t{2}},
          {"plain_feature_dim", int64_t{4}},
          {"out_fields", int64_t{2}}};
}

// g of C_8 on the observations: the rotating camera's plane turns (quarter turns are pixel
// permutations), the eye-in-hand view does not change, low-dim vectors turn.
TensorDict rotate_image_observations(const PolicyShapes& shapes, const TensorDict& obs, int g) {
  TensorDict out = rotate_observations(shapes, obs, 2.0 * std::numbers::pi * g / kOrder);
  const Tensor& bird = obs.at("bird");
  const Tensor steps = reshape(bird, {-1, 3, bird.size(3), bird.size(4)});
  out["bird"] =
      reshape(equi::rotate_image_plane(steps, equi::CyclicGroup(kOrder), g), bird.shape());
  return out;
}

TEST(ImageEncoders, ImageEquiIsExactForQuarterTurnsAndFeedsTheEquivariantField) {
  const PolicyShapes shapes = image_shapes();
  Pair pair = make_pair("image_equi", "equi_unet1d", shapes, 7, small_image_equi_params());
  EXPECT_EQ(pair.encoder->condition_spec().dim, 2 * kOrder);
  EXPECT_EQ(pair.encoder->condition_spec().group_order, kOrder);
  Rng rng(5);
  const TensorDict obs = test_observations(shapes, rng);
  const Tensor x = Tensor::randn({kBatch, shapes.horizon, shapes.action_dim}, rng);
  const Tensor t = Tensor::from_vector({kBatch}, {0.3, 0.8});
  NoGradGuard no_grad;
  const Tensor cond = pair.encoder->forward(obs);
  const Tensor out = pair.forward(obs, x, t);
  const equi::FieldType type = equi::FieldType::regular(equi::CyclicGroup(kOrder), 2);
  for (int g = 0; g < kOrder; ++g) {
    const TensorDict turned = rotate_image_observations(shapes, obs, g);
    const double cond_error =
        relative_error(pair.encoder->forward(turned), equi::act_on_channels(cond, type, g, -1));
    const double angle = 2.0 * std::numbers::pi * g / kOrder;
    const double field_error =
        relative_error(pair.forward(turned, rotate_planar(x, shapes.action_layout, angle), t),
                       rotate_planar(out, shapes.action_layout, angle));
    std::cout << "image_equi (+ equi_unet1d), g = " << g << ": " << cond_error << " ("
              << field_error << ")\n";
    if (g % 2 == 0) {  // quarter turns: exact
      EXPECT_LE(cond_error, 1e-5) << g;
      EXPECT_LE(field_error, 1e-5) << g;
    } else {  // 45 degrees on random (not smooth) images: defined only approximately
      EXPECT_GT(cond_error, 0.0) << g;
    }
  }
}

TEST(ImageEncoders, ImageCnnJoinsEachCameraWithTheProprioception) {
  PolicyShapes shapes = image_shapes();
  shapes.observations["bird"].shape = {3, 36, 36};  // a ResNet-18 needs 32 pixels or more
  Pair pair = make_pair("image_cnn", "unet1d", shapes, 7,
                        {{"cameras", std::vector<std::string>{"bird", "hand"}},
                         {"base_width", int64_t{4}},
                         {"channels_per_group", int64_t{2}},
                         {"feature_dim", int64_t{5}},
                         {"num_keypoints", int64_t{4}}});
  // To * (2 cameras * 5 + eef 3 + goal_dir 2).
  EXPECT_EQ(pair.encoder->condition_spec().dim, 2 * (2 * 5 + 3 + 2));
  Rng rng(6);
  const TensorDict obs = test_observations(shapes, rng);
  const Tensor x = Tensor::randn({kBatch, shapes.horizon, shapes.action_dim}, rng);
  Tensor out = pair.forward(obs, x, Tensor::from_vector({kBatch}, {0.3, 0.8}));
  EXPECT_EQ(out.shape(), x.shape());
  sum(out * out).backward();
  for (const auto& [name, p] : pair.encoder->named_parameters()) {
    ASSERT_TRUE(p.grad().defined()) << name;
  }
}

TEST(ImageEncoders, ImageEquiWithoutPlainCamerasListedTakesEveryOtherImage) {
  Given params = small_image_equi_params();
  params["plain_cameras"] = std::vector<std::string>{};
  const PolicyShapes shapes = image_shapes();
  const Pair every_other = make_pair("image_equi", "equi_unet1d", shapes, 7, params);
  const Pair hand = make_pair("image_equi", "equi_unet1d", shapes, 7, small_image_equi_params());
  EXPECT_EQ(every_other.encoder->parameter_count(), hand.encoder->parameter_count());
}

TEST(ImageEncoders, CamerasThatDoNotFitAreRefusedNamingThem) {
  const PolicyShapes shapes = image_shapes();
  Given params = small_image_equi_params();
  params["rotating_camera"] = std::string("hand_typo");
  std::string message =
      user_error([&] { make_pair("image_equi", "equi_unet1d", shapes, 7, params); });
  EXPECT_NE(message.find("rotating_camera: 'hand_typo' is not an image observation of this task "
                         "(available: bird, hand)"),
            std::string::npos)
      << message;
  PolicyShapes wide = shapes;
  wide.observations["bird"].shape = {3, 20, 24};
  message = user_error(
      [&] { make_pair("image_equi", "equi_unet1d", wide, 7, small_image_equi_params()); });
  EXPECT_NE(message.find("expected square [3, S, S]"), std::string::npos) << message;
  message = user_error([&] {
    make_pair("image_cnn", "unet1d", test_shapes(), 7,
              {{"cameras", std::vector<std::string>{"camera"}}});
  });
  EXPECT_NE(message.find("H, W >= 32"), std::string::npos) << message;
}

}  // namespace
}  // namespace efflow
