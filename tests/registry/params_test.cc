// Params: validation against ParamSpecs (types and declared ranges or choices), coercions,
// defaults and typed reads.
#include "efflow/base/params.h"

#include <gtest/gtest.h>

#include <cmath>

namespace efflow {
namespace {

std::vector<ParamSpec> specs() {
  return {{"delta_t", ParamType::kDouble, 0.01, "finite-difference step"},
          {"steps", ParamType::kInt, int64_t{100}, "diffusion steps"},
          {"clip", ParamType::kBool, true, "clip samples"},
          {"schedule", ParamType::kString, std::string("cos"), "noise schedule"},
          {"nfe", ParamType::kIntList, std::vector<int64_t>{1, 2}, "steps to evaluate"},
          {"scales", ParamType::kDoubleList, std::vector<double>{0.5}, "scales"},
          {"names", ParamType::kStringList, std::vector<std::string>{"a"}, "names"}};
}

TEST(ParamsTest, FillsDefaultsAndKeepsGivenValues) {
  Params p = Params::validated(specs(), {{"steps", int64_t{7}}}, "policy.objective");
  EXPECT_EQ(p.get_int("steps"), 7);
  EXPECT_DOUBLE_EQ(p.get_double("delta_t"), 0.01);
  EXPECT_TRUE(p.get_bool("clip"));
  EXPECT_EQ(p.get_string("schedule"), "cos");
  EXPECT_EQ(p.get_int_list("nfe"), (std::vector<int64_t>{1, 2}));
  EXPECT_EQ(p.get_double_list("scales"), (std::vector<double>{0.5}));
  EXPECT_EQ(p.get_string_list("names"), (std::vector<std::string>{"a"}));
  EXPECT_EQ(p.values().size(), 7u);
}

TEST(ParamsTest, CoercesIntsToDoublesAndEmptyLists) {
  Params p = Params::validated(specs(),
                               {{"delta_t", int64_t{1}},
                                {"scales", std::vector<int64_t>{1, 2}},
                                {"names", std::vector<int64_t>{}}},
                               "");
  EXPECT_TRUE(std::holds_alternative<double>(p.values().at("delta_t")));
  EXPECT_DOUBLE_EQ(p.get_double("delta_t"), 1.0);
  EXPECT_EQ(p.get_double_list("scales"), (std::vector<double>{1.0, 2.0}));
  EXPECT_TRUE(p.get_string_list("names").empty());
}

TEST(ParamsTest, RejectsWrongTypesAndUnknownKeysWithPath) {
  try {
    Params::validated(specs(), {{"steps", 1.5}}, "policy.objective");
    FAIL() << "accepted a double for an int";
  } catch (const UserError& e) {
    EXPECT_STREQ(e.what(), "policy.objective.steps: expected int, got double 1.5");
  }
  try {
    Params::validated(specs(), {{"delta_tt", 1.5}}, "policy.objective");
    FAIL() << "accepted an unknown key";
  } catch (const UserError& e) {
    EXPECT_STREQ(e.what(), "policy.objective.delta_tt: unknown key (did you mean delta_t?)");
  }
  try {
    Params::validated(specs(), {{"clip", int64_t{1}}}, "");
    FAIL() << "accepted an int for a bool";
  } catch (const UserError& e) {
    EXPECT_STREQ(e.what(), "clip: expected bool, got int 1");
  }
}

TEST(ParamsTest, ReadingUndeclaredOrMistypedIsAnInternalError) {
  Params p = Params::validated(specs(), {}, "");
  EXPECT_THROW(p.get_int("missing"), InternalError);
  EXPECT_THROW(p.get_string("steps"), InternalError);
  EXPECT_DOUBLE_EQ(p.get_double("steps"), 100.0);  // ints read as doubles are fine
}

// Error text of validating `given` against `specs` under "policy.velocity_field".
std::string rejection(const std::vector<ParamSpec>& specs,
                      const std::map<std::string, ParamValue>& given) {
  try {
    Params::validated(specs, given, "policy.velocity_field");
  } catch (const UserError& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted " << param_value_string(given.begin()->second);
  return "";
}

std::vector<ParamSpec> ranged_specs() {
  return {{"group_order", ParamType::kInt, int64_t{8}, "C_N", ParamDomain::between(1, 64)},
          {"delta_t", ParamType::kDouble, 0.01, "step", ParamDomain::above(0.0).and_below(1.0)},
          {"layers", ParamType::kInt, int64_t{2}, "depth", ParamDomain::at_least(1)},
          {"weight", ParamType::kDouble, 1.0, "weight", ParamDomain::below(2.0)},
          {"form", ParamType::kString, std::string("reference"), "which form",
           ParamDomain::one_of({"reference", "paper"})},
          // Designated initializers declare the same as the named constructors.
          {"hidden_dims", ParamType::kIntList, std::vector<int64_t>{8}, "widths", {.min = 1}},
          {"scales",
           ParamType::kDoubleList,
           std::vector<double>{0.5},
           "scales",
           {.min = 0.0, .max = 1.0}},
          {"keys",
           ParamType::kStringList,
           std::vector<std::string>{},
           "keys",
           {.choices = {"eef", "goal"}}}};
}

TEST(ParamDomainTest, AcceptsTheBoundariesThatAreInclusive) {
  Params p = Params::validated(ranged_specs(),
                               {{"group_order", int64_t{1}},
                                {"layers", int64_t{1}},
                                {"weight", -1e9},
                                {"form", std::string("paper")},
                                {"hidden_dims", std::vector<int64_t>{1, 1000}},
                                {"scales", std::vector<int64_t>{0, 1}},
                                {"keys", std::vector<std::string>{"goal", "eef"}}},
                               "");
  EXPECT_EQ(p.get_int("group_order"), 1);
  EXPECT_EQ(p.get_string("form"), "paper");
  EXPECT_EQ(p.get_double_list("scales"), (std::vector<double>{0.0, 1.0}));
  EXPECT_EQ(
      Params::validated(ranged_specs(), {{"group_order", int64_t{64}}}, "").get_int("group_order"),
      64);
  EXPECT_DOUBLE_EQ(
      Params::validated(ranged_specs(), {{"delta_t", 0.999}}, "").get_double("delta_t"), 0.999);
  // An empty list has no element outside the domain.
  Params::validated(ranged_specs(), {{"hidden_dims", std::vector<int64_t>{}}}, "");
}

TEST(ParamDomainTest, RejectsValuesOutsideWithTheFullKeyPath) {
  const std::vector<ParamSpec> specs = ranged_specs();
  EXPECT_EQ(rejection(specs, {{"group_order", int64_t{0}}}),
            "policy.velocity_field.group_order: expected an int in [1, 64], got 0");
  EXPECT_EQ(rejection(specs, {{"group_order", int64_t{65}}}),
            "policy.velocity_field.group_order: expected an int in [1, 64], got 65");
  EXPECT_EQ(rejection(specs, {{"delta_t", 0.0}}),
            "policy.velocity_field.delta_t: expected a double in (0.0, 1.0), got 0.0");
  EXPECT_EQ(rejection(specs, {{"delta_t", int64_t{1}}}),
            "policy.velocity_field.delta_t: expected a double in (0.0, 1.0), got 1.0");
  EXPECT_EQ(rejection(specs, {{"delta_t", std::nan("")}}),
            "policy.velocity_field.delta_t: expected a double in (0.0, 1.0), got .nan");
  EXPECT_EQ(rejection(specs, {{"layers", int64_t{0}}}),
            "policy.velocity_field.layers: expected an int >= 1, got 0");
  EXPECT_EQ(rejection(specs, {{"weight", 2.0}}),
            "policy.velocity_field.weight: expected a double < 2.0, got 2.0");
  EXPECT_EQ(rejection(specs, {{"form", std::string("x")}}),
            "policy.velocity_field.form: expected one of 'reference', 'paper', got 'x'");
}

TEST(ParamDomainTest, ChecksEveryListElementAndNamesItsIndex) {
  const std::vector<ParamSpec> specs = ranged_specs();
  EXPECT_EQ(rejection(specs, {{"hidden_dims", std::vector<int64_t>{4, 0, -1}}}),
            "policy.velocity_field.hidden_dims[1]: expected an int >= 1, got 0");
  EXPECT_EQ(rejection(specs, {{"scales", std::vector<double>{0.5, 1.5}}}),
            "policy.velocity_field.scales[1]: expected a double in [0.0, 1.0], got 1.5");
  EXPECT_EQ(rejection(specs, {{"keys", std::vector<std::string>{"eef", "camera"}}}),
            "policy.velocity_field.keys[1]: expected one of 'eef', 'goal', got 'camera'");
}

TEST(ParamDomainTest, DescribesTheDomainInWords) {
  const std::vector<ParamSpec> specs = ranged_specs();
  std::vector<std::string> words;
  for (const ParamSpec& spec : specs) words.push_back(param_domain_string(spec));
  EXPECT_EQ(words, (std::vector<std::string>{"[1, 64]", "(0.0, 1.0)", ">= 1", "< 2.0",
                                             "one of 'reference', 'paper'", ">= 1", "[0.0, 1.0]",
                                             "one of 'eef', 'goal'"}));
  EXPECT_EQ(param_domain_string({"x", ParamType::kInt, int64_t{1}, "no domain"}), "");
  EXPECT_EQ(param_domain_string({"x", ParamType::kDouble, 1.0, "", ParamDomain::above(0.0)}),
            "> 0.0");
  EXPECT_EQ(param_domain_string({"x", ParamType::kInt, int64_t{1}, "", ParamDomain::at_most(5)}),
            "<= 5");
  EXPECT_EQ(param_domain_string(
                {"x", ParamType::kDouble, 0.5, "", ParamDomain::at_least(0.0).and_at_most(1.5)}),
            "[0.0, 1.5]");
  EXPECT_EQ(param_domain_string(
                {"x", ParamType::kDouble, 0.5, "", ParamDomain::at_least(0.0).and_below(1.0)}),
            "[0.0, 1.0)");
}

TEST(ParamDomainTest, DeclarationsThatCannotHoldAreProblems) {
  EXPECT_EQ(param_spec_problem(ranged_specs()[0]), "");
  EXPECT_EQ(param_spec_problem({"n", ParamType::kInt, int64_t{0}, "", {.min = 1}}),
            "its default 0 is outside its domain (expected an int >= 1, got 0)");
  EXPECT_EQ(
      param_spec_problem({"n", ParamType::kIntList, std::vector<int64_t>{1, 0}, "", {.min = 1}}),
      "its default [1, 0] is outside its domain (element 1: expected an int >= 1, got 0)");
  EXPECT_EQ(param_spec_problem({"s", ParamType::kString, std::string("a"), "", {.min = 1}}),
            "declares bounds but is of type string");
  EXPECT_EQ(param_spec_problem({"n", ParamType::kInt, int64_t{1}, "", {.choices = {"a"}}}),
            "declares choices but is of type int");
  EXPECT_EQ(param_spec_problem(
                {"n", ParamType::kInt, int64_t{1}, "", ParamDomain::at_least(1).and_below(1)}),
            "its bounds [1, 1) admit no value");
  EXPECT_EQ(param_spec_problem({"n", ParamType::kInt, int64_t{1}, "", ParamDomain::between(2, 1)}),
            "its bounds [2, 1] admit no value");
  EXPECT_EQ(param_spec_problem({"n", ParamType::kInt, 1.5, ""}),
            "declared int but its default is a double");
  // A declaration that cannot hold is the plugin's bug, not the user's.
  EXPECT_THROW(Params::validated({{"n", ParamType::kInt, int64_t{0}, "", {.min = 1}}}, {}, ""),
               InternalError);
}

TEST(ParamsTest, ValueStringsReadLikeYaml) {
  EXPECT_EQ(param_value_string(ParamValue(true)), "true");
  EXPECT_EQ(param_value_string(ParamValue(int64_t{-3})), "-3");
  EXPECT_EQ(param_value_string(ParamValue(2.0)), "2.0");
  EXPECT_EQ(param_value_string(ParamValue(0.1)), "0.1");
  EXPECT_EQ(param_value_string(ParamValue(1e-20)), "1e-20");
  EXPECT_EQ(param_value_string(ParamValue(std::string())), "\"\"");
  EXPECT_EQ(param_value_string(ParamValue(std::vector<int64_t>{1, 3, 5})), "[1, 3, 5]");
  EXPECT_EQ(param_value_string(ParamValue(std::vector<std::string>{"a", "b"})), "[a, b]");
  EXPECT_STREQ(param_type_name(ParamType::kDoubleList), "double list");
}

}  // namespace
}  // namespace efflow
