// Every config shipped in configs/ loads (its defaults resolve), dumps to YAML that loads back
// to the same config, and validates: against the experiment schema the core units register
// (files under configs/experiments/ in full, the others as fragments) and, for plugin blocks,
// against the plugins found in this build; their datasets are not required (CI has none). Sweep
// files (configs/sweeps/) are sweeps: each expands and every one of its jobs validates.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>

#include "efflow/config/config.h"
#include "efflow/lab/sweep.h"
#include "efflow/registry/registry.h"
#include "efflow/registry/schema.h"
#include "efflow/train/experiment.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::vector<fs::path> shipped_configs() {
  std::vector<fs::path> files;
  for (const auto& entry : fs::recursive_directory_iterator(EFFLOW_SOURCE_DIR "/configs")) {
    if (entry.is_regular_file() && entry.path().extension() == ".yaml") {
      files.push_back(entry.path());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

// Where plugin blocks sit in an experiment config, and their kinds.
const std::vector<std::pair<std::string, std::string>> kPluginBlocks = {
    {"task", "task"},
    {"policy.encoder", "encoder"},
    {"policy.velocity_field", "velocity_field"},
    {"policy.objective", "objective"},
    {"policy.sampler", "sampler"}};

// The shipped configs name datasets under data/ that CI never collects: everything else is
// checked without them, and full validation may refuse only that (naming data.path).
const ValidationOptions kWithoutData{/*require_data=*/false};

template <typename Validate>
void expect_valid_or_missing_data(Validate validate) {
  try {
    validate();
  } catch (const UserError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("data.path: no dataset file '"), std::string::npos) << what;
  }
}

TEST(ShippedConfigsTest, BaseConfigsExist) {
  std::set<std::string> names;
  for (const fs::path& file : shipped_configs()) {
    names.insert(fs::relative(file, EFFLOW_SOURCE_DIR "/configs").string());
  }
  EXPECT_TRUE(names.count("base/train.yaml"));
  EXPECT_TRUE(names.count("base/eval.yaml"));
  Config base = Config::load(EFFLOW_SOURCE_DIR "/configs/base/default.yaml");
  EXPECT_GT(base.at("train.steps").as_int(), 0);
  EXPECT_GT(base.at("train.batch_size").as_int(), 0);
  EXPECT_GT(base.at("train.lr").as_double(), 0.0);
  base.at("train.seed").as_int();
  EXPECT_GT(base.at("train.log_every").as_int(), 0);
  EXPECT_GE(base.at("train.checkpoint_every").as_int(), 0);
  EXPECT_FALSE(base.at("eval.nfe").as_int_list().empty());
  EXPECT_GE(base.at("eval.samples").as_int(), 4000);
}

TEST(ShippedConfigsTest, EveryConfigLoadsRoundTripsAndValidates) {
  const Registry& registry = Registry::global();
  std::set<std::string> kinds;
  for (const PluginComponent& c : registry.components()) kinds.insert(c.kind);
  const ConfigSchema& schema = experiment_schema();
  // With no plugins built (a partial build), plugin blocks are only checked for a `type:`.
  const Registry* plugins = registry.components().empty() ? nullptr : &registry;
  std::vector<fs::path> files = shipped_configs();
  ASSERT_FALSE(files.empty());
  for (const fs::path& file : files) {
    SCOPED_TRACE(file.string());
    if (file.parent_path().filename() == "sweeps") {
      if (plugins) {
        EXPECT_FALSE(load_sweep(file.string(), registry, kWithoutData).jobs.empty());
        expect_valid_or_missing_data([&] { load_sweep(file.string(), registry); });
      }
      continue;
    }
    // A file whose defaults name the obs group's choice (policies: "../networks/equi_${obs}",
    // itself or through a policy file it builds on) is checked with every observation kind; an
    // experiment with each of them too.
    std::vector<std::vector<std::string>> choices = {{}};
    const bool experiment = file.parent_path().filename() == "experiments";
    bool names_obs = read_text(file).find("${obs}") != std::string::npos;
    if (!names_obs && !experiment) {
      try {
        Config::load(file.string());
      } catch (const UserError& e) {
        names_obs = std::string(e.what()).find("config group 'obs'") != std::string::npos;
        if (!names_obs) throw;
      }
    }
    if (names_obs) choices = {{"obs=state"}, {"obs=image"}};
    // (A data-only experiment, with no task: block, takes low-dim observations only.)
    if (experiment && read_text(file).find("obs/state") != std::string::npos &&
        Config::load(file.string()).find("task")) {
      choices.push_back({"obs=image"});
    }
    for (const std::vector<std::string>& choice : choices) {
      SCOPED_TRACE(choice.empty() ? "" : choice.front());
      Config config = Config::load(file.string(), choice);
      Config again = Config::parse(config.to_yaml(), "dump of " + file.string());
      EXPECT_TRUE(again.root().same_value(config.root())) << config.to_yaml();
      if (!schema.empty()) schema.validate(config.root(), plugins, /*partial=*/!experiment);
      // An experiment is checked whole as efflow train checks it (task variant, data section).
      // Without its dataset first (CI has no data/), then as train checks it: that may refuse
      // only the missing dataset.
      if (experiment && plugins) {
        validate_experiment(config, registry, kWithoutData);
        expect_valid_or_missing_data([&] { validate_experiment(config, registry); });
      }
      for (const auto& [path, kind] : kPluginBlocks) {
        const ConfigNode* block = config.find(path);
        if (block == nullptr || !block->is_map() || !block->has("type")) continue;
        std::string block_kind = kind;
        // A task block names either a simulated task or a toy distribution (kind toy_task).
        if (kind == "task" && registry.has("toy_task", block->at("type").as_string())) {
          block_kind = "toy_task";
        }
        if (!kinds.count(block_kind)) continue;  // no plugins of that kind in this build
        ConfigNode plugin_block = *block;
        if (block_kind == "task") plugin_block.erase("variant");  // efflow's key, not the plugin's
        resolve_plugin(registry, block_kind, plugin_block);
      }
    }
  }
}

// obs=image turns every policy of the ablation into its image form: the equivariant ones get
// the paper's encoder, the plain ones Diffusion Policy's, with the cameras and the crop.
TEST(ShippedConfigsTest, ObsImageGivesEveryPolicyItsImageEncoder) {
  const std::string experiment = EFFLOW_SOURCE_DIR "/configs/experiments/bullet_state.yaml";
  for (const char* policy :
       {"efficientflow", "noacc", "nonequi", "equicfm", "equimf", "equidiff", "dp_c"}) {
    SCOPED_TRACE(policy);
    const Config state = Config::load(experiment, {std::string("policy=") + policy});
    const Config image = Config::load(experiment, {std::string("policy=") + policy, "obs=image"});
    const std::string encoder = state.at("policy.encoder.type").as_string();
    EXPECT_EQ(image.at("policy.encoder.type").as_string(),
              encoder == "state_equi" ? "image_equi" : "image_cnn");
    EXPECT_EQ(config_node_to_yaml(image.at("policy.velocity_field")),
              config_node_to_yaml(state.at("policy.velocity_field")));
    EXPECT_EQ(image.at("data.cameras").as_string_list(),
              (std::vector<std::string>{"agentview", "robot0_eye_in_hand"}));
    EXPECT_EQ(image.at("data.image_crop").as_int(), 76);
    EXPECT_EQ(state.find("data.cameras"), nullptr);
  }
}

// A user's file outside the tree reuses a shipped experiment and swaps its task: the
// experiment's own group choices (obs/state, the policy) are its defaults, so `${obs}` resolves;
// the task is merged once, the user's one; the command line still overrides every group.
TEST(ShippedConfigsTest, AUsersFileReusesAnExperimentWithItsGroupDefaults) {
  const fs::path dir = fs::temp_directory_path() / ("efflow_users_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "mine.yaml") << "defaults: [experiments/bullet_state, tasks/lift_d1]\n"
                                      "name: mine\n";
  const Config mine = Config::load((dir / "mine.yaml").string());
  EXPECT_EQ(mine.at("task.type").as_string(), "lift");
  EXPECT_EQ(mine.at("data.path").as_string(), "data/lift_d1.hdf5");
  EXPECT_EQ(mine.at("policy.encoder.type").as_string(), "state_equi");
  EXPECT_EQ(mine.at("name").as_string(), "mine");
  // Only lift_d1 was merged, not bullet_state's stack_d1 under it.
  for (const std::string& source : mine.sources()) {
    EXPECT_EQ(source.find("stack_d1"), std::string::npos) << source;
  }
  if (!Registry::global().components().empty())
    validate_experiment(mine, Registry::global(), kWithoutData);
  const Config image =
      Config::load((dir / "mine.yaml").string(), {"task=stack_d1", "obs=image", "policy=nonequi"});
  EXPECT_EQ(image.at("task.type").as_string(), "stack");
  EXPECT_EQ(image.at("policy.encoder.type").as_string(), "image_cnn");

  // A sweep file there names the installed experiment by its config name, found on the same
  // search path as a `defaults:` entry.
  std::ofstream(dir / "sweep.yaml") << "experiment: experiments/toy_cfm\n"
                                       "grid: {train: {seed: [0, 1]}}\n";
  if (!Registry::global().components().empty()) {
    const SweepSpec spec = load_sweep((dir / "sweep.yaml").string(), Registry::global());
    EXPECT_EQ(fs::path(spec.experiment),
              fs::path(EFFLOW_SOURCE_DIR "/configs/experiments/toy_cfm.yaml").lexically_normal());
    EXPECT_EQ(spec.jobs.size(), 2u);
  }
  fs::remove_all(dir);
}

// Setting only a plugin block's type keeps its other keys and checks them against the new
// plugin: those it declares are used, one it does not is refused by name and where it was set.
TEST(ShippedConfigsTest, ATypeOverrideKeepsTheBlocksKeysForTheNewPlugin) {
  const Registry& registry = Registry::global();
  if (registry.components().empty()) GTEST_SKIP() << "no plugins built";
  const std::string experiment = EFFLOW_SOURCE_DIR "/configs/experiments/bullet_state.yaml";
  const Config plain = Config::load(experiment, {"policy=nonequi"});
  const Config swapped =
      Config::load(experiment, {"policy=nonequi", "policy.velocity_field.type=equi_unet1d"});
  EXPECT_EQ(swapped.at("policy.velocity_field.type").as_string(), "equi_unet1d");
  EXPECT_EQ(swapped.at("policy.velocity_field.down_dims").as_int_list(),
            plain.at("policy.velocity_field.down_dims").as_int_list());
  try {
    validate_experiment(Config::load(experiment, {"policy.velocity_field.type=unet1d"}), registry);
    ADD_FAILURE() << "equi_unet1d's group_order was accepted for unet1d";
  } catch (const UserError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("policy.velocity_field.group_order: unknown key"), std::string::npos)
        << what;
    EXPECT_NE(what.find("configs/networks/equi_state.yaml"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace efflow
