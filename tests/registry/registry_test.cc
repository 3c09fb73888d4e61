// The plugin registry against the fixture libraries of tests/plugin_fixtures.
#include "efflow/registry/registry.h"

#include <dlfcn.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "../plugin_fixtures/test_widget.h"
#include "../support/user_error.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;
using testing::TestWidget;

std::string fixture(const std::string& folder, const std::string& name) {
  return std::string(EFFLOW_FIXTURE_PLUGIN_DIR) + "/" + folder + "/efflow_plugin_" + name + ".so";
}
const std::string kWidgets = fixture("good", "test_widgets");
const std::string kHostile = fixture("hostile", "hostile_widgets");

// The fixture libraries register test_widget, a kind of these tests' own (the loader refuses
// kinds no interface defines).
[[maybe_unused]] const bool kTestWidgetKnown = (Registry::add_kind(TestWidget::kKind), true);

using test_support::user_error;

TEST(RegistryTest, LoadsAndListsFixtureLibrary) {
  Registry registry;
  registry.load_library(kWidgets);
  std::vector<PluginComponent> all = registry.components();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].kind, "test_widget");
  EXPECT_EQ(all[0].name, "adder");
  EXPECT_EQ(all[0].summary, "adds offset * repeat");
  EXPECT_EQ(all[0].library_name, "test_widgets");
  EXPECT_EQ(all[0].library_version, "1.2.3");
  EXPECT_EQ(all[0].library_path, fs::canonical(kWidgets).string());
  EXPECT_EQ(all[0].entry->params.size(), 7u);
  EXPECT_EQ(all[1].name, "multiplier");
  EXPECT_TRUE(registry.has("test_widget", "multiplier"));
  EXPECT_FALSE(registry.has("objective", "multiplier"));
}

TEST(RegistryTest, LoadingTheSameLibraryTwiceIsHarmless) {
  Registry registry;
  registry.load_library(kWidgets);
  registry.load_library(kWidgets);
  EXPECT_EQ(registry.components().size(), 2u);
}

TEST(RegistryTest, CreatesWithGivenParamsAndDefaults) {
  Registry registry;
  registry.load_library(kWidgets);
  auto adder = registry.create<TestWidget>(
      "adder", {{"offset", 2.5}, {"repeat", int64_t{2}}, {"tags", std::vector<std::string>{"a"}}},
      "widget");
  EXPECT_DOUBLE_EQ(adder->apply(1.0), 6.0);
  EXPECT_EQ(adder->label(), "adder/3/3/1");  // weights, sizes from defaults; one tag

  auto defaults = registry.create<TestWidget>("adder", std::map<std::string, ParamValue>{}, "w");
  EXPECT_DOUBLE_EQ(defaults->apply(1.0), 2.0);
  EXPECT_EQ(defaults->label(), "adder/3/3/0");

  // An int where a double is declared is accepted (YAML writes 3 for 3.0).
  auto multiplier = registry.create<TestWidget>("multiplier", {{"factor", int64_t{3}}}, "w");
  EXPECT_DOUBLE_EQ(multiplier->apply(2.0), 6.0);
}

TEST(RegistryTest, UnknownNameSuggestsNearest) {
  Registry registry;
  registry.load_library(kWidgets);
  std::string message = user_error([&] {
    registry.create<TestWidget>("addr", std::map<std::string, ParamValue>{}, "policy.widget");
  });
  EXPECT_EQ(message,
            "policy.widget: unknown test_widget 'addr' (did you mean adder?); known: adder, "
            "multiplier (a plugin of your own: add its folder to EFFLOW_PLUGIN_PATH)");
  // A folder of EFFLOW_PLUGIN_PATH that is not there is named.
  ::setenv("EFFLOW_PLUGIN_PATH", "/nonexistent/efflow-plugins", 1);
  message = user_error([&] { registry.find("test_widget", "addr", ""); });
  ::unsetenv("EFFLOW_PLUGIN_PATH");
  EXPECT_NE(message.find("EFFLOW_PLUGIN_PATH folder '/nonexistent/efflow-plugins' does not exist"),
            std::string::npos)
      << message;
  message = user_error([&] { registry.find("test_widget", "zzzzzzzz", ""); });
  EXPECT_EQ(message.find("did you mean"), std::string::npos) << message;
  EXPECT_NE(message.find("known: adder, multiplier"), std::string::npos) << message;
}

TEST(RegistryTest, UnknownKindSaysNothingIsLoadedAndWhereItLooked) {
  Registry registry;
  registry.load_library(kWidgets);
  std::string message =
      user_error([&] { registry.find("objective", "adder", "policy.objective"); });
  EXPECT_NE(message.find("policy.objective: unknown objective 'adder': no objective plugins are "
                         "loaded (searched:"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("note: 'adder' is a test_widget"), std::string::npos) << message;
}

TEST(RegistryTest, WrongParamTypeNamesFullKeyPath) {
  Registry registry;
  registry.load_library(kWidgets);
  std::string message = user_error([&] {
    registry.create<TestWidget>("adder", {{"offset", std::string("abc")}}, "policy.widget");
  });
  EXPECT_EQ(message, "policy.widget.offset: expected double, got string abc");
  message = user_error([&] {
    registry.create<TestWidget>("adder", {{"sizes", std::vector<double>{1.5}}}, "w");
  });
  EXPECT_EQ(message, "w.sizes: expected int list, got double list [1.5]");
}

TEST(RegistryTest, UnknownParamSuggestsNearest) {
  Registry registry;
  registry.load_library(kWidgets);
  std::string message = user_error([&] {
    registry.create<TestWidget>("adder", {{"ofset", 1.0}}, "policy.widget");
  });
  EXPECT_EQ(message, "policy.widget.ofset: unknown key (did you mean offset?)");
  message = user_error([&] {
    registry.create<TestWidget>("multiplier", {{"zzzzzz", 1.0}}, "policy.widget");
  });
  EXPECT_EQ(message, "policy.widget.zzzzzz: unknown key (expected one of: factor)");
}

TEST(RegistryTest, FactoryErrorsGetTheContext) {
  Registry registry;
  registry.load_library(kWidgets);
  std::string message = user_error([&] {
    registry.create<TestWidget>("adder", {{"repeat", int64_t{-1}}}, "policy.widget");
  });
  EXPECT_EQ(message, "policy.widget: repeat: must be >= 0, got -1");
}

TEST(RegistryTest, RefusesAbiVersionMismatchNamingTheFile) {
  Registry registry;
  const std::string path = fixture("abi_mismatch", "bad_abi");
  std::string message = user_error([&] { registry.load_library(path); });
  EXPECT_NE(message.find(fs::canonical(path).string()), std::string::npos) << message;
  EXPECT_NE(message.find("plugin ABI version 99, but this efflow"), std::string::npos) << message;
  EXPECT_NE(message.find("expects " + std::to_string(EFFLOW_PLUGIN_ABI_VERSION)), std::string::npos)
      << message;
  EXPECT_TRUE(registry.components().empty());
}

TEST(RegistryTest, RefusesDescriptorSizeMismatchNamingTheFile) {
  Registry registry;
  const std::string path = fixture("size_mismatch", "bad_size");
  std::string message = user_error([&] { registry.load_library(path); });
  EXPECT_NE(message.find(fs::canonical(path).string()), std::string::npos) << message;
  EXPECT_NE(message.find("plugin descriptor size " +
                         std::to_string(sizeof(EfflowPluginDescriptor) + 8) + " bytes"),
            std::string::npos)
      << message;
}

// ParamSpec sits in a std::vector inside each entry, so only its own size check sees a change of
// its layout (as when ParamDomain was added).
TEST(RegistryTest, RefusesParamSpecSizeMismatchNamingTheFile) {
  Registry registry;
  const std::string path = fixture("param_spec_size_mismatch", "bad_param_spec_size");
  std::string message = user_error([&] { registry.load_library(path); });
  EXPECT_NE(message.find(fs::canonical(path).string()), std::string::npos) << message;
  EXPECT_NE(message.find("plugin parameter declaration (ParamSpec) size " +
                         std::to_string(sizeof(ParamSpec) - 8) +
                         " bytes, but this efflow expects " + std::to_string(sizeof(ParamSpec))),
            std::string::npos)
      << message;
  EXPECT_TRUE(registry.components().empty());
}

TEST(RegistryTest, ReportsDlopenErrorVerbatimWithPath) {
  const std::string path = fs::canonical(fixture("unresolved", "unresolved")).string();
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  ASSERT_EQ(handle, nullptr);
  const std::string expected = dlerror();
  EXPECT_NE(expected.find("efflow_fixture_symbol_nobody_defines"), std::string::npos);

  Registry registry;
  std::string message = user_error([&] { registry.load_library(path); });
  EXPECT_EQ(message, "plugin library " + path + ": dlopen failed: " + expected);
}

TEST(RegistryTest, ReportsNonLibraryFile) {
  const fs::path dir =
      fs::temp_directory_path() / ("efflow_registry_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path garbage = dir / "efflow_plugin_garbage.so";
  std::ofstream(garbage) << "not a shared library\n";
  Registry registry;
  std::string message = user_error([&] { registry.load_library(garbage.string()); });
  EXPECT_NE(message.find("plugin library " + fs::canonical(garbage).string() + ": dlopen failed: "),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("efflow_plugin_garbage.so"), std::string::npos) << message;
  fs::remove_all(dir);

  message = user_error([&] { registry.load_library("/nonexistent/efflow_plugin_x.so"); });
  EXPECT_EQ(message, "plugin library /nonexistent/efflow_plugin_x.so: no such file");
}

TEST(RegistryTest, RefusesLibraryWithoutEntryPoint) {
  Registry registry;
  const std::string path = fixture("no_entry", "no_entry");
  std::string message = user_error([&] { registry.load_library(path); });
  EXPECT_NE(
      message.find(fs::canonical(path).string() + ": no entry point 'efflow_plugin_descriptor'"),
      std::string::npos)
      << message;
}

TEST(RegistryTest, DuplicateKindAndNameNamesBothFiles) {
  Registry registry;
  registry.load_library(kWidgets);
  const std::string copy = fixture("duplicate", "test_widgets_copy");
  std::string message = user_error([&] { registry.load_library(copy); });
  EXPECT_EQ(message, "duplicate plugin test_widget/adder: defined in " +
                         fs::canonical(kWidgets).string() + " and in " +
                         fs::canonical(copy).string());
  // The refused library added nothing.
  EXPECT_EQ(registry.find("test_widget", "adder", "").library_name, "test_widgets");
  EXPECT_EQ(registry.components().size(), 2u);
}

TEST(RegistryTest, SearchPathIsTreeThenPluginPathFolders) {
  const std::string good = std::string(EFFLOW_FIXTURE_PLUGIN_DIR) + "/good";
  ::setenv("EFFLOW_PLUGIN_PATH", (good + "::/nonexistent/folder").c_str(), 1);
  std::vector<std::string> path = Registry::search_path();
  ASSERT_EQ(path.size(), 3u);
  // This test links the build tree's core libraries, so the tree folder is the build tree's.
  EXPECT_EQ(path[0], EFFLOW_BUILD_DIR "/plugins");
  EXPECT_EQ(path[1], good);
  EXPECT_EQ(path[2], "/nonexistent/folder");

  Registry registry;
  registry.load_search_path();  // missing folders are skipped
  EXPECT_TRUE(registry.has("test_widget", "adder"));
  EXPECT_EQ(registry.find("test_widget", "adder", "").library_path,
            fs::canonical(kWidgets).string());

  // A folder that holds a refused library makes the whole search fail, naming the file.
  ::setenv("EFFLOW_PLUGIN_PATH", (std::string(EFFLOW_FIXTURE_PLUGIN_DIR) + "/abi_mismatch").c_str(),
           1);
  Registry other;
  std::string message = user_error([&] { other.load_search_path(); });
  EXPECT_NE(message.find("efflow_plugin_bad_abi.so"), std::string::npos) << message;
  ::unsetenv("EFFLOW_PLUGIN_PATH");
}

TEST(NearestNameTest, SuggestsOnlyCloseNames) {
  std::vector<std::string> names = {"cfm", "fabo", "consistency_fm", "meanflow", "ddpm"};
  EXPECT_EQ(nearest_name("fabbo", names), "fabo");
  EXPECT_EQ(nearest_name("FABO", names), "fabo");
  EXPECT_EQ(nearest_name("meanflwo", names), "meanflow");  // a swap is one edit
  EXPECT_EQ(nearest_name("cmf", names), "cfm");
  EXPECT_EQ(nearest_name("consistency", names), "consistency_fm");
  EXPECT_EQ(nearest_name("flow", names), "");  // 4 letters allow 1 edit
  EXPECT_EQ(nearest_name("consistencyfm", names), "consistency_fm");
  EXPECT_EQ(nearest_name("unet", names), "");
  EXPECT_EQ(nearest_name("x", {}), "");
}

TEST(RegistryTest, RefusesAnUnknownKindNamingTheLibrary) {
  Registry registry;
  const std::string path = fs::canonical(fixture("bogus_kind", "bogus_kind_widgets")).string();
  const std::string message = user_error([&] { registry.load_library(path); });
  EXPECT_EQ(message, "plugin library " + path +
                         ": bogus_kind/thing: unknown plugin kind 'bogus_kind'; known kinds: "
                         "encoder, objective, sampler, task, test_widget, toy_task, "
                         "velocity_field");
  EXPECT_TRUE(registry.components().empty());  // its well-formed widget is not kept either
}

TEST(RegistryTest, PluginKindsFromTheEnvironmentAreAccepted) {
  ::setenv("EFFLOW_PLUGIN_KINDS", "something_else:bogus_kind", 1);
  Registry registry;
  registry.load_library(fixture("bogus_kind", "bogus_kind_widgets"));
  ::unsetenv("EFFLOW_PLUGIN_KINDS");
  EXPECT_TRUE(registry.has("bogus_kind", "thing"));
  EXPECT_TRUE(registry.has("test_widget", "fine"));
}

TEST(RegistryTest, RefusesAnEntryPointThatThrowsNamingTheLibrary) {
  Registry registry;
  const std::string path =
      fs::canonical(fixture("throwing_descriptor", "throwing_descriptor")).string();
  const std::string message = user_error([&] { registry.load_library(path); });
  EXPECT_EQ(message, "plugin library " + path +
                         ": its entry point efflow_plugin_descriptor threw: descriptor exploded "
                         "while declaring parameters");
  EXPECT_TRUE(registry.components().empty());
}

TEST(RegistryTest, FactoryFailuresAreUserErrorsNamingThePluginAndLibrary) {
  Registry registry;
  registry.load_library(kHostile);
  const std::string library = fs::canonical(kHostile).string();
  auto failure = [&](const std::string& name) {
    return user_error([&] { registry.create<TestWidget>(name, Params(), "policy.widget"); });
  };
  EXPECT_EQ(failure("thrower"), "policy.widget: plugin test_widget/thrower (library " + library +
                                    ") failed to construct: boom");
  EXPECT_EQ(failure("hog"), "policy.widget: plugin test_widget/hog (library " + library +
                                ") failed to construct: std::bad_alloc");
  EXPECT_EQ(failure("alien"), "policy.widget: plugin test_widget/alien (library " + library +
                                  ") failed to construct: an exception that is not a "
                                  "std::exception");
  EXPECT_EQ(failure("nothing"), "policy.widget: plugin test_widget/nothing (library " + library +
                                    "): its factory returned null");
  // Without a context the message still names the plugin.
  EXPECT_EQ(user_error([&] {
              registry.instantiate(registry.find("test_widget", "thrower", ""), Params(), "");
            }),
            "plugin test_widget/thrower (library " + library + ") failed to construct: boom");
}

TEST(RegistryTest, DeclaredUpperBoundsRefuseHugeIntsBeforeTheFactoryRuns) {
  Registry registry;
  registry.load_library(kHostile);
  const std::string message = user_error([&] {
    registry.create<TestWidget>("sized", {{"width", int64_t{INT64_MAX}}}, "policy.widget");
  });
  EXPECT_EQ(message, "policy.widget.width: expected an int in [1, 65536], got 9223372036854775807");
  EXPECT_NE(registry.create<TestWidget>("sized", {{"width", int64_t{65536}}}, ""), nullptr);
}

}  // namespace
}  // namespace efflow
