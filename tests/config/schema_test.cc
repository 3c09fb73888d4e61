// Config validation: sections, plugin blocks against the registry, the experiment schema.
#include "efflow/registry/schema.h"

#include <gtest/gtest.h>

#include "../plugin_fixtures/test_widget.h"
#include "../support/user_error.h"
#include "efflow/config/config.h"

namespace efflow {
namespace {

using testing::TestWidget;

using test_support::user_error;

const Registry& widgets() {
  static Registry* registry = [] {
    Registry::add_kind(TestWidget::kKind);  // the fixtures' own kind
    auto* r = new Registry();
    r->load_library(EFFLOW_FIXTURE_PLUGIN_DIR "/good/efflow_plugin_test_widgets.so");
    return r;
  }();
  return *registry;
}

std::vector<ParamSpec> train_specs() {
  return {{"steps", ParamType::kInt, int64_t{1000}, "optimizer steps"},
          {"lr", ParamType::kDouble, 1e-3, "learning rate"},
          {"nfe", ParamType::kIntList, std::vector<int64_t>{1}, "evaluated NFEs"}};
}

ConfigSchema experiment() {
  ConfigSchema policy("the policy");
  policy.plugin("widget", TestWidget::kKind, /*required=*/true, "the widget")
      .plugin("spare", TestWidget::kKind, /*required=*/false)
      .field({"candidates", ParamType::kInt, int64_t{5}, "noise samples per decision"});
  ConfigSchema train("training");
  for (const ParamSpec& spec : train_specs()) train.field(spec);
  ConfigSchema top;
  top.field({"name", ParamType::kString, std::string("run"), "run name"})
      .section("train", train)
      .section("policy", policy)
      .free_form("notes");
  return top;
}

TEST(SectionParamsTest, FillsDefaultsAndChecksTypes) {
  Config c = Config::parse("train:\n  steps: 20\n  lr: 1\n", "exp.yaml");
  Params p = section_params(c.at("train"), train_specs());
  EXPECT_EQ(p.get_int("steps"), 20);
  EXPECT_DOUBLE_EQ(p.get_double("lr"), 1.0);
  EXPECT_EQ(p.get_int_list("nfe"), std::vector<int64_t>{1});
  // An absent section is all defaults.
  Params defaults = section_params(ConfigNode(), train_specs());
  EXPECT_EQ(defaults.get_int("steps"), 1000);

  Config bad = Config::parse("train:\n  steps: 20\n  stpes: 3\n  lr: fast\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { section_params(bad.at("train"), train_specs()); }),
            "exp.yaml:3: train.stpes: unknown key (did you mean steps?)");
  Config wrong = Config::parse("train:\n  lr: fast\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { section_params(wrong.at("train"), train_specs()); }),
            "exp.yaml:2: train.lr: expected double, got string 'fast'");
  Config scalar = Config::parse("train: 5\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { section_params(scalar.at("train"), train_specs()); }),
            "exp.yaml:1: train: expected a map of keys, got int 5");
}

TEST(PluginBlockTest, ReadsTypeAndValues) {
  Config c = Config::parse(
      "widget: {type: adder, offset: 2, label: x, sizes: [1, 2], weights: [1, 2.5], "
      "tags: [a, b]}\n",
      "exp.yaml");
  EXPECT_EQ(plugin_type(c.at("widget"), "test_widget"), "adder");
  std::map<std::string, ParamValue> values = plugin_values(c.at("widget"));
  EXPECT_EQ(values.size(), 5u);
  EXPECT_EQ(std::get<int64_t>(values.at("offset")), 2);
  EXPECT_EQ(std::get<std::vector<int64_t>>(values.at("sizes")), (std::vector<int64_t>{1, 2}));
  EXPECT_EQ(std::get<std::vector<double>>(values.at("weights")), (std::vector<double>{1, 2.5}));
  EXPECT_EQ(std::get<std::vector<std::string>>(values.at("tags")).size(), 2u);
  // The same values pass the registry's in-memory validation.
  auto widget = widgets().create<TestWidget>("adder", values, "widget");
  EXPECT_DOUBLE_EQ(widget->apply(1.0), 3.0);

  Config no_type = Config::parse("widget: {offset: 2}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { plugin_type(no_type.at("widget"), "test_widget"); }),
            "exp.yaml:1: widget: missing 'type' (the name of a test_widget plugin)");
}

TEST(PluginBlockTest, CreatesFromConfigWithFileAndPathInErrors) {
  Config c = Config::parse("policy:\n  widget:\n    type: adder\n    offset: 0.5\n    repeat: 4\n",
                           "exp.yaml");
  auto widget = create_plugin<TestWidget>(widgets(), c.at("policy.widget"));
  EXPECT_DOUBLE_EQ(widget->apply(0.0), 2.0);

  Config typo = Config::parse("policy:\n  widget:\n    type: adder\n    ofset: 0.5\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { create_plugin<TestWidget>(widgets(), typo.at("policy.widget")); }),
            "exp.yaml:4: policy.widget.ofset: unknown key (did you mean offset?)");
  Config name = Config::parse("policy:\n  widget:\n    type: addr\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { create_plugin<TestWidget>(widgets(), name.at("policy.widget")); }),
            "exp.yaml:3: policy.widget.type: unknown test_widget 'addr' (did you mean adder?); "
            "known: adder, multiplier (a plugin of your own: add its folder to "
            "EFFLOW_PLUGIN_PATH)");
  Config type = Config::parse("policy:\n  widget: {type: adder, repeat: 1.5}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { create_plugin<TestWidget>(widgets(), type.at("policy.widget")); }),
            "exp.yaml:2: policy.widget.repeat: expected int, got double 1.5");
  Config list = Config::parse("policy:\n  widget: {type: adder, sizes: 3}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { create_plugin<TestWidget>(widgets(), list.at("policy.widget")); }),
            "exp.yaml:2: policy.widget.sizes: expected int list such as [1, 2], got int 3");
  // The factory's message starts with the parameter's name: it is placed at that key.
  Config factory =
      Config::parse("policy:\n  widget:\n    type: adder\n    repeat: -2\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { create_plugin<TestWidget>(widgets(), factory.at("policy.widget")); }),
            "exp.yaml:4: policy.widget.repeat: must be >= 0, got -2");
}

std::vector<ParamSpec> ranged_specs() {
  return {{"form",
           ParamType::kString,
           std::string("reference"),
           "which form",
           {.choices = {"reference", "paper"}}},
          {"group_order", ParamType::kInt, int64_t{8}, "C_N", {.min = 1, .max = 64}},
          {"hidden_dims", ParamType::kIntList, std::vector<int64_t>{8}, "widths", {.min = 1}}};
}

TEST(SectionParamsTest, ChecksDeclaredRangesAndChoicesAtTheKeysLine) {
  Config good = Config::parse(
      "policy:\n  objective:\n    form: paper\n    group_order: 64\n    hidden_dims: [1, 2]\n",
      "exp.yaml");
  Params p = section_params(good.at("policy.objective"), ranged_specs());
  EXPECT_EQ(p.get_string("form"), "paper");
  EXPECT_EQ(p.get_int("group_order"), 64);

  Config form =
      Config::parse("policy:\n  objective:\n    group_order: 2\n    form: x\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { section_params(form.at("policy.objective"), ranged_specs()); }),
            "exp.yaml:4: policy.objective.form: expected one of 'reference', 'paper', got 'x'");
  Config order = Config::parse("policy:\n  objective: {group_order: 0}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { section_params(order.at("policy.objective"), ranged_specs()); }),
            "exp.yaml:2: policy.objective.group_order: expected an int in [1, 64], got 0");
  // A list element is named by its index, at its own line.
  Config list =
      Config::parse("policy:\n  objective:\n    hidden_dims:\n      - 4\n      - 0\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { section_params(list.at("policy.objective"), ranged_specs()); }),
            "exp.yaml:5: policy.objective.hidden_dims[1]: expected an int >= 1, got 0");
  // The same check runs for config sections (ConfigSchema fields).
  ConfigSchema schema;
  for (const ParamSpec& spec : ranged_specs()) schema.field(spec);
  Config top = Config::parse("group_order: 99\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { schema.validate(top.root(), nullptr); }),
            "exp.yaml:1: group_order: expected an int in [1, 64], got 99");
}

// A string list names keys or cameras: a name given twice (which would be encoded, or
// weighted, twice) is refused at the repeat's own line, in config sections and plugin blocks.
TEST(SectionParamsTest, AStringListThatRepeatsANameIsRefused) {
  ConfigSchema schema;
  schema.field({"cameras", ParamType::kStringList, std::vector<std::string>{}, "cameras"});
  Config twice = Config::parse("cameras:\n  - agentview\n  - birdview\n  - agentview\n", "e.yaml");
  EXPECT_EQ(user_error([&] { schema.validate(twice.root(), nullptr); }),
            "e.yaml:4: cameras[2]: 'agentview' is already element 0 (each name at most once)");
  Config once = Config::parse("cameras: [agentview, birdview]\n", "e.yaml");
  EXPECT_NO_THROW(schema.validate(once.root(), nullptr));
  EXPECT_EQ(user_error([&] {
              Params::validated({{"keys", ParamType::kStringList, std::vector<std::string>{}, "k"}},
                                {{"keys", std::vector<std::string>{"cube_pos", "cube_pos"}}},
                                "policy.encoder");
            }),
            "policy.encoder.keys[1]: 'cube_pos' is already element 0 (each name at most once)");
}

// A UserError thrown by `message`'s owner, rethrown in `block`.
std::string placed(const ConfigNode& block, const std::string& message) {
  return user_error([&] { with_block_context(block, [&] { throw UserError(message); }); });
}

TEST(BlockContextTest, NamesTheBlockOrTheKeyTheMessageStartsWith) {
  Config c = Config::parse(
      "policy:\n"                         // 1
      "  candidates: 4\n"                 // 2
      "  velocity_field:\n"               // 3
      "    type: equi_unet1d\n"           // 4
      "    group_order: 4\n"              // 5
      "    down_dims: [8, 16]\n"          // 6
      "  encoder: {type: state_equi}\n",  // 7
      "exp.yaml");
  const ConfigNode& policy = c.at("policy");
  const ConfigNode& field = c.at("policy.velocity_field");
  // Not about a key: the block's own location.
  EXPECT_EQ(placed(field, "the action layout does not cover the action"),
            "exp.yaml:4: policy.velocity_field: the action layout does not cover the action");
  EXPECT_EQ(placed(field, "equi_unet1d: layout: no"),
            "exp.yaml:4: policy.velocity_field: equi_unet1d: layout: no");
  // A key the block sets: its line and full path.
  EXPECT_EQ(placed(field, "group_order: 4, but the encoder's condition has group_order 8"),
            "exp.yaml:5: policy.velocity_field.group_order: 4, but the encoder's condition has "
            "group_order 8");
  EXPECT_EQ(placed(field, "down_dims[1]: too wide"),
            "exp.yaml:6: policy.velocity_field.down_dims[1]: too wide");
  // A key left at its default stays in the message.
  EXPECT_EQ(placed(field, "kernel_size: must be odd"),
            "exp.yaml:4: policy.velocity_field: kernel_size: must be odd");
  // Through nested blocks, by "a: b: ..." or "a.b: ...".
  EXPECT_EQ(placed(policy, "velocity_field: group_order: 4 is not 8"),
            "exp.yaml:5: policy.velocity_field.group_order: 4 is not 8");
  EXPECT_EQ(placed(policy, "velocity_field.down_dims: too deep"),
            "exp.yaml:6: policy.velocity_field.down_dims: too deep");
  EXPECT_EQ(placed(policy, "encoder: keys: 'x' is not an observation"),
            "exp.yaml:7: policy.encoder: keys: 'x' is not an observation");
  // The block's own path is not repeated; an already located error passes unchanged.
  EXPECT_EQ(placed(policy, "policy: the objective needs a second time"),
            "exp.yaml:2: policy: the objective needs a second time");
  EXPECT_EQ(placed(policy, "policy.candidates: must be <= 3"),
            "exp.yaml:2: policy.candidates: must be <= 3");
  EXPECT_EQ(user_error([&] {
              with_block_context(policy, [&] { c.at("policy.velocity_field.type").as_int(); });
            }),
            "exp.yaml:4: policy.velocity_field.type: expected int, got string 'equi_unet1d'");
  // Without an error, f's result comes back.
  EXPECT_EQ(with_block_context(policy, [] { return 7; }), 7);
}

TEST(ConfigSchemaTest, AcceptsAValidConfig) {
  Config c = Config::parse(
      "name: a\ntrain: {steps: 3}\npolicy: {widget: {type: multiplier, factor: 3}}\n"
      "notes: {anything: [goes]}\n",
      "exp.yaml");
  ConfigSchema schema = experiment();
  schema.validate(c.root(), &widgets());
  EXPECT_EQ(schema.params(c.root()).get_string("name"), "a");
  EXPECT_EQ(schema.sections().at("policy").params(c.at("policy")).get_int("candidates"), 5);
  EXPECT_EQ(schema.keys(), (std::vector<std::string>{"name", "train", "policy", "notes"}));
}

TEST(ConfigSchemaTest, RejectsUnknownKeysAtEveryLevel) {
  ConfigSchema schema = experiment();
  Config top = Config::parse("nmae: a\npolicy: {widget: {type: adder}}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { schema.validate(top.root(), &widgets()); }),
            "exp.yaml:1: nmae: unknown key (did you mean name?)");
  Config section = Config::parse("policy:\n  widget: {type: adder}\n  candidate: 3\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { schema.validate(section.root(), &widgets()); }),
            "exp.yaml:3: policy.candidate: unknown key (did you mean candidates?)");
  Config far = Config::parse("policy:\n  widget: {type: adder}\n  zzzzzz: 3\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { schema.validate(far.root(), &widgets()); }),
            "exp.yaml:3: policy.zzzzzz: unknown key (expected one of: candidates, widget, spare)");
  Config param = Config::parse("policy:\n  widget: {type: adder, ofset: 1}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { schema.validate(param.root(), &widgets()); }),
            "exp.yaml:2: policy.widget.ofset: unknown key (did you mean offset?)");
  // Without a registry only the type is checked.
  schema.validate(param.root(), nullptr);
}

TEST(ConfigSchemaTest, RequiredBlocksMustBePresentUnlessPartial) {
  ConfigSchema schema = experiment();
  Config c = Config::parse("policy:\n  candidates: 2\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { schema.validate(c.root(), &widgets()); }),
            "exp.yaml:2: policy: missing 'widget' (a test_widget block such as {type: NAME, ...})");
  schema.validate(c.root(), &widgets(), /*partial=*/true);
  Config no_policy = Config::parse("name: x\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { schema.validate(no_policy.root(), &widgets()); }),
            "exp.yaml:1: missing 'policy' (the policy)");
  schema.validate(no_policy.root(), &widgets(), /*partial=*/true);
  Config fragment = Config::parse("policy:\n  widget: {offset: 2}\n", "base.yaml");
  schema.validate(fragment.root(), &widgets(), /*partial=*/true);
}

TEST(ConfigSchemaTest, ExperimentSchemaCollectsRegisteredSections) {
  // Sections registered by this test binary (core units do the same from their own files).
  const ConfigSchema& schema = experiment_schema();
  EXPECT_NE(schema.sections().count("schema_test_section"), 0u);
  Config c = Config::parse("schema_test_section: {level: 3}\n", "exp.yaml");
  EXPECT_EQ(schema.sections()
                .at("schema_test_section")
                .params(c.at("schema_test_section"))
                .get_int("level"),
            3);
}

ConfigSchema schema_test_section() {
  ConfigSchema s("only for schema_test");
  s.field({"level", ParamType::kInt, int64_t{1}, "a level"});
  return s;
}
EFFLOW_CONFIG_SECTION("schema_test_section", schema_test_section);

}  // namespace
}  // namespace efflow
