// Config validation: sections, plugin blocks against the registry, the experiment schema.
#include "efflow/config/schema.h"

#include <gtest/gtest.h>

#include "../plugin_fixtures/test_widget.h"

namespace efflow {
namespace {

using testing::TestWidget;

template <class Body>
std::string user_error(Body body) {
  try {
    body();
  } catch (const UserError& error) {
    return error.what();
  }
  ADD_FAILURE() << "expected a UserError";
  return "";
}

const Registry& widgets() {
  static Registry* registry = [] {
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
            "known: adder, multiplier");
  Config type = Config::parse("policy:\n  widget: {type: adder, repeat: 1.5}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { create_plugin<TestWidget>(widgets(), type.at("policy.widget")); }),
            "exp.yaml:2: policy.widget.repeat: expected int, got double 1.5");
  Config list = Config::parse("policy:\n  widget: {type: adder, sizes: 3}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { create_plugin<TestWidget>(widgets(), list.at("policy.widget")); }),
            "exp.yaml:2: policy.widget.sizes: expected int list such as [1, 2], got int 3");
  Config factory = Config::parse("policy:\n  widget: {type: adder, repeat: -2}\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { create_plugin<TestWidget>(widgets(), factory.at("policy.widget")); }),
            "exp.yaml:2: policy.widget: repeat: must be >= 0, got -2");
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
