// Huge maps through the config layer: the duplicate check, composition, overrides and
// validation are linear in the number of keys. A speed bound, so it runs in Release only
// (label speed; tests/CMakeLists.txt).
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>

#include "../support/user_error.h"
#include "efflow/config/config.h"
#include "efflow/registry/schema.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

using test_support::user_error;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::string many_keys(int n, const std::string& indent = "") {
  std::string text;
  text.reserve(static_cast<size_t>(n) * 16);
  for (int i = 0; i < n; ++i)
    text += indent + "k" + std::to_string(i) + ": " + std::to_string(i) + "\n";
  return text;
}

// The pairwise duplicate check made 200k keys take minutes (a million: most of an hour); every
// step a huge map goes through (reading, the duplicate check, composition, overrides,
// validation) is linear now. Each test reads its 200k keys once, about a second here (most of it
// yaml-cpp); the bound leaves room for a loaded 2-core machine, where quadratic work would still
// take minutes.
constexpr double kManyKeysSeconds = 10.0;
constexpr int kManyKeys = 200000;

TEST(ManyKeysTest, ADuplicateAmongAHugeMapIsFoundQuickly) {
  const std::string text = many_keys(kManyKeys) + "k12345: again\n";
  const auto start = std::chrono::steady_clock::now();
  const std::string message = user_error([&] { Config::parse(text, "big.yaml"); });
  EXPECT_LT(seconds_since(start), kManyKeysSeconds);
  EXPECT_EQ(message, "big.yaml:200001: k12345: duplicate key (first at line 12346)");
}

TEST(ManyKeysTest, AHugeMapIsComposedOverriddenAndRefusedByValidationQuickly) {
  const fs::path dir = fs::temp_directory_path() / ("efflow_big_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "base.yaml") << "train:\n" << many_keys(kManyKeys / 4, "  ");
  std::ofstream(dir / "exp.yaml") << "defaults: [base]\ntrain:\n" << many_keys(kManyKeys, "  ");
  const auto start = std::chrono::steady_clock::now();
  Config c = Config::load((dir / "exp.yaml").string(), {"train.k5=five"});
  ASSERT_EQ(c.at("train").size(), static_cast<size_t>(kManyKeys));
  EXPECT_EQ(c.at("train.k5").as_string(), "five");
  EXPECT_EQ(c.at("train.k199999").as_int(), 199999);

  ConfigSchema top;
  top.section("train", ConfigSchema().field({"steps", ParamType::kInt, int64_t{1}, "steps"}));
  const std::string message = user_error([&] { top.validate(c.root(), nullptr); });
  EXPECT_NE(message.find("train.k0: unknown key"), std::string::npos) << message;

  c.mutable_root().mutable_find("train")->set("type", ConfigNode::from_string("a"));
  c.apply_override("train.type=b");  // another type keeps the other keys
  EXPECT_EQ(c.at("train").size(), static_cast<size_t>(kManyKeys) + 1);
  EXPECT_EQ(c.at("train.type").as_string(), "b");
  EXPECT_LT(seconds_since(start), kManyKeysSeconds);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace efflow
