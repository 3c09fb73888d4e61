// Params: validation against ParamSpecs, coercions, defaults and typed reads.
#include "efflow/registry/params.h"

#include <gtest/gtest.h>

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
