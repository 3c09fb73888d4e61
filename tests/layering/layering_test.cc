// The layers of core/ (core/CMakeLists.txt) as the source tree and the built libraries have them:
// every #include "efflow/<folder>/..." of core/ and plugins/ goes down the picture, never up or
// sideways, and the runtime a robot links (with the plugins a policy is made of) needs none of
// the simulator's, dataset's, config files' or plots' libraries.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <regex>
#include <set>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

// Each folder of core/ with its rank: a file may include its own folder and folders of a lower
// rank only. Folders of one rank are siblings and may not include each other (config, data and
// sim stand side by side on policy; policy and registry do not know each other). The libraries
// group the ranks: base | tensor nn equi (engine) | policy registry runtime (policy) | config |
// data | sim | train | lab.
const std::map<std::string, int>& folder_ranks() {
  static const std::map<std::string, int> ranks = {
      {"base", 0},    {"tensor", 1}, {"nn", 2},   {"equi", 3}, {"policy", 4}, {"registry", 4},
      {"runtime", 5}, {"config", 6}, {"data", 6}, {"sim", 6},  {"train", 7},  {"lab", 8}};
  return ranks;
}

// What a plugin of each kind may include: the components of a policy only what a deployed
// runtime links (up to the policy layer); tasks the simulator as well.
std::set<std::string> plugin_may_include(const std::string& kind) {
  std::set<std::string> allowed = {"base", "tensor", "nn", "equi", "policy", "registry"};
  if (kind == "tasks") allowed.insert("sim");
  return allowed;
}

struct Include {
  std::string file;  // relative to the tree's root
  int line;
  std::string folder;  // of the included header: efflow/<folder>/...
};

std::vector<Include> efflow_includes(const fs::path& root, const fs::path& dir) {
  static const std::regex include(R"(^\s*#\s*include\s*[<"]efflow/([A-Za-z0-9_]+)/)");
  std::vector<Include> out;
  if (!fs::is_directory(root / dir)) return out;
  for (const auto& entry : fs::recursive_directory_iterator(root / dir)) {
    const std::string ext = entry.path().extension().string();
    if (!entry.is_regular_file() || (ext != ".h" && ext != ".cc" && ext != ".c")) continue;
    std::ifstream in(entry.path());
    std::string text;
    for (int line = 1; std::getline(in, text); ++line) {
      std::smatch m;
      if (std::regex_search(text, m, include)) {
        out.push_back({fs::relative(entry.path(), root).string(), line, m[1].str()});
      }
    }
  }
  return out;
}

// "core/tensor/x.h:3: includes efflow/train/ (rank 7 above tensor's 1)" for every include of
// `root`'s core/ and plugins/ that goes against the picture; empty when there is none.
std::vector<std::string> layering_violations(const fs::path& root) {
  std::vector<std::string> out;
  const auto& ranks = folder_ranks();
  for (const Include& inc : efflow_includes(root, "core")) {
    const fs::path file(inc.file);  // core/<folder>/...
    const std::string from = std::next(file.begin())->string();
    const std::string where =
        inc.file + ":" + std::to_string(inc.line) + ": includes efflow/" + inc.folder + "/";
    auto f = ranks.find(from), t = ranks.find(inc.folder);
    if (f == ranks.end()) {
      out.push_back(inc.file + ": core/" + from + "/ is in no layer (tests/layering)");
    } else if (t == ranks.end()) {
      out.push_back(where + ", a folder in no layer");
    } else if (inc.folder != from && t->second >= f->second) {
      out.push_back(where + " (rank " + std::to_string(t->second) + ", not below " + from + "'s " +
                    std::to_string(f->second) + ")");
    }
  }
  for (const Include& inc : efflow_includes(root, "plugins")) {
    const fs::path file(inc.file);  // plugins/<kind>/<name>/...
    const std::string kind = std::next(file.begin())->string();
    if (!plugin_may_include(kind).count(inc.folder)) {
      out.push_back(inc.file + ":" + std::to_string(inc.line) + ": a plugin of " + kind +
                    " includes efflow/" + inc.folder + "/, which its layer does not link");
    }
  }
  return out;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) out += l + "\n";
  return out;
}

TEST(Layering, EveryIncludeOfTheTreeGoesDownThePicture) {
  const std::vector<std::string> violations = layering_violations(EFFLOW_SOURCE_DIR);
  EXPECT_TRUE(violations.empty()) << joined(violations);
  // The scan saw the tree (a wrong root would pass vacuously).
  EXPECT_GT(efflow_includes(EFFLOW_SOURCE_DIR, "core").size(), 300u);
  EXPECT_GT(efflow_includes(EFFLOW_SOURCE_DIR, "plugins").size(), 50u);
}

class LayeringOfATree : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ =
        fs::temp_directory_path() /
        ("efflow_layering_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
         "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  void write(const std::string& file, const std::string& text) {
    fs::create_directories((root_ / file).parent_path());
    std::ofstream(root_ / file) << text;
  }
  fs::path root_;
};

TEST_F(LayeringOfATree, AnIncludeUpOrSidewaysIsNamedWithItsLine) {
  write("core/nn/linear.cc",
        "#include \"efflow/tensor/tensor.h\"\n#include \"efflow/base/error.h\"\n");
  write("core/tensor/ops.h", "// x\n#include \"efflow/train/trainer.h\"\n");
  write("core/data/robomimic.h", "#include <efflow/sim/task.h>\n");
  write("core/policy/policy.h", "#include \"efflow/registry/registry.h\"\n");
  write("core/train/trainer.cc",
        "#include \"efflow/lab/sweep.h\"\n#include \"efflow/sim/world.h\"\n");
  const std::vector<std::string> v = layering_violations(root_);
  ASSERT_EQ(v.size(), 4u) << joined(v);
  const std::string all = joined(v);
  EXPECT_NE(all.find("core/tensor/ops.h:2: includes efflow/train/"), std::string::npos) << all;
  EXPECT_NE(all.find("core/data/robomimic.h:1: includes efflow/sim/"), std::string::npos) << all;
  EXPECT_NE(all.find("core/policy/policy.h:1: includes efflow/registry/"), std::string::npos);
  EXPECT_NE(all.find("core/train/trainer.cc:1: includes efflow/lab/"), std::string::npos) << all;
}

TEST_F(LayeringOfATree, APolicyComponentPluginMayNotReachTheSimulatorButATaskMay) {
  write("plugins/fields/mlp/mlp.cc", "#include \"efflow/sim/world.h\"\n");
  write("plugins/tasks/lift/lift.cc", "#include \"efflow/sim/world.h\"\n");
  write("plugins/tasks/lift/register.cc", "#include \"efflow/train/trainer.h\"\n");
  const std::vector<std::string> v = layering_violations(root_);
  ASSERT_EQ(v.size(), 2u) << joined(v);
  EXPECT_NE(v[0].find("plugins/"), std::string::npos);
}

TEST_F(LayeringOfATree, AFolderOfCoreInNoLayerIsReported) {
  write("core/widgets/w.h", "#include \"efflow/base/error.h\"\n");
  const std::vector<std::string> v = layering_violations(root_);
  ASSERT_EQ(v.size(), 1u) << joined(v);
  EXPECT_NE(v[0].find("core/widgets/ is in no layer"), std::string::npos) << v[0];
}

// The shared libraries `ldd` resolves for `file` (every one, transitively).
std::string ldd(const std::string& file) {
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(("ldd '" + file + "' 2>&1").c_str(), "r"),
                                             pclose);
  std::string out;
  std::array<char, 4096> buffer{};
  while (pipe && fgets(buffer.data(), buffer.size(), pipe.get()) != nullptr) out += buffer.data();
  return out;
}

// The libraries of the simulator, the datasets, the config files and the plots.
const std::vector<std::string> kForbidden = {
    "libBullet",      "libLinearMath",    "libceres",        "libopencv",
    "libhdf5",        "libyaml-cpp",      "libplplot",       "libefflow_sim",
    "libefflow_data", "libefflow_config", "libefflow_train", "libefflow_lab"};

std::vector<std::string> forbidden_in(const std::string& ldd_output) {
  std::vector<std::string> found;
  for (const auto& name : kForbidden) {
    if (ldd_output.find(name) != std::string::npos) found.push_back(name);
  }
  return found;
}

TEST(Layering, TheRuntimeAndThePluginsOfAPolicyLinkNoSimulatorDatasetConfigOrPlotLibrary) {
  const std::string runtime = ldd(EFFLOW_RUNTIME_LIBRARY);
  ASSERT_NE(runtime.find("libefflow_policy"), std::string::npos) << runtime;
  EXPECT_TRUE(forbidden_in(runtime).empty()) << joined(forbidden_in(runtime)) << runtime;
  int components = 0;
  for (const auto& entry : fs::directory_iterator(EFFLOW_BUILD_DIR "/plugins")) {
    const std::string name = entry.path().filename().string();
    static const std::regex component("efflow_plugin_(encoder|field|objective|sampler)_.*\\.so");
    if (!std::regex_match(name, component)) continue;
    ++components;
    const std::string out = ldd(entry.path().string());
    EXPECT_TRUE(forbidden_in(out).empty()) << name << ": " << joined(forbidden_in(out)) << out;
  }
  EXPECT_GE(components, 16);  // 4 encoders, 3 fields, 5 objectives, 4 samplers
}

TEST(Layering, TheCheckOfLinkedLibrariesSeesTheSimulator) {
  // The same check on the simulator's own layer must find what it forbids (else it could not
  // fail).
  const std::string sim = ldd(EFFLOW_SIM_LIBRARY);
  const std::vector<std::string> found = forbidden_in(sim);
  // (Debian's Ceres is a static library: it is inside libefflow_sim, not beside it.)
  EXPECT_NE(std::find(found.begin(), found.end(), "libBullet"), found.end()) << sim;
  EXPECT_NE(std::find(found.begin(), found.end(), "libopencv"), found.end()) << sim;
}

}  // namespace
