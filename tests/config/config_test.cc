// Config: YAML typing, composition by `defaults:`, overrides, dumps that load back the same.
#include "efflow/config/config.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "../support/user_error.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

using test_support::user_error;

// A scratch configs/ tree; paths in messages are relative to the working directory, so the
// tests run from its parent.
class ConfigFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("efflow_config_test_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(root_ / "configs");
    old_cwd_ = fs::current_path();
    fs::current_path(root_);
  }
  void TearDown() override {
    fs::current_path(old_cwd_);
    fs::remove_all(root_);
  }
  void write(const std::string& relative, const std::string& text) {
    fs::path path = root_ / relative;
    fs::create_directories(path.parent_path());
    std::ofstream(path) << text;
  }
  fs::path root_;
  fs::path old_cwd_;
};

TEST(ConfigParseTest, ScalarsFollowYaml12CoreSchema) {
  Config c = Config::parse(
      "i: 42\nneg: -7\nhex: 0x1F\nd: 0.5\nexp: 1e-4\nwhole: 3.0\ninf: .inf\n"
      "t: true\nf: False\nyes_word: yes\nquoted: \"5\"\ns: hello\nn: null\nempty:\n"
      "tilde: ~\nlist: [1, 2.5, x]\n",
      "inline.yaml");
  EXPECT_EQ(c.at("i").as_int(), 42);
  EXPECT_EQ(c.at("neg").as_int(), -7);
  EXPECT_EQ(c.at("hex").as_int(), 31);
  EXPECT_DOUBLE_EQ(c.at("d").as_double(), 0.5);
  EXPECT_DOUBLE_EQ(c.at("exp").as_double(), 1e-4);
  EXPECT_EQ(c.at("whole").kind(), ConfigNode::Kind::kDouble);
  EXPECT_TRUE(std::isinf(c.at("inf").as_double()));
  EXPECT_DOUBLE_EQ(c.at("i").as_double(), 42.0);  // ints are doubles too
  EXPECT_TRUE(c.at("t").as_bool());
  EXPECT_FALSE(c.at("f").as_bool());
  EXPECT_EQ(c.at("yes_word").as_string(), "yes");  // YAML 1.2: not a bool
  EXPECT_EQ(c.at("quoted").as_string(), "5");
  EXPECT_EQ(c.at("s").as_string(), "hello");
  EXPECT_TRUE(c.at("n").is_null());
  EXPECT_TRUE(c.at("empty").is_null());
  EXPECT_TRUE(c.at("tilde").is_null());
  const ConfigNode& list = c.at("list");
  ASSERT_EQ(list.size(), 3u);
  EXPECT_EQ(list[0].kind(), ConfigNode::Kind::kInt);
  EXPECT_EQ(list[1].kind(), ConfigNode::Kind::kDouble);
  EXPECT_EQ(list[2].kind(), ConfigNode::Kind::kString);
  EXPECT_EQ(list[2].path(), "list[2]");
}

TEST(ConfigParseTest, TypeErrorsNameFileLinePathAndExpectation) {
  Config c = Config::parse("train:\n  steps: lots\n  lr: 1e-3\n  nfe: [1, x]\n", "cfg.yaml");
  EXPECT_EQ(user_error([&] { c.at("train.steps").as_int(); }),
            "cfg.yaml:2: train.steps: expected int, got string 'lots'");
  EXPECT_EQ(
      user_error([&] { c.at("train.lr").as_string(); }),
      "cfg.yaml:3: train.lr: expected string, got double 1e-3 (quote it to make it a string)");
  EXPECT_EQ(user_error([&] { c.at("train.nfe").as_int_list(); }),
            "cfg.yaml:4: train.nfe[1]: expected int, got string 'x'");
  EXPECT_EQ(user_error([&] { c.at("train.steps").as_int_list(); }),
            "cfg.yaml:2: train.steps: expected int list such as [1, 2], got string 'lots'");
  EXPECT_EQ(user_error([&] { c.at("train.batch"); }), "cfg.yaml:2: train: missing key 'batch'");
  EXPECT_EQ(user_error([&] { c.at("train.steps.x"); }),
            "cfg.yaml:2: train.steps: expected a map, got string 'lots'");
}

TEST(ConfigParseTest, RejectsBadYaml) {
  EXPECT_NE(user_error([] { Config::parse("a: [1, 2\n", "bad.yaml"); }).find("bad.yaml:"),
            std::string::npos);
  EXPECT_EQ(user_error([] { Config::parse("a: 1\nb: 2\na: 3\n", "dup.yaml"); }),
            "dup.yaml:3: a: duplicate key (first at line 1)");
  EXPECT_EQ(user_error([] { Config::parse("- 1\n- 2\n", "list.yaml"); }),
            "list.yaml:1: expected a map of keys at the top level, got a list");
  EXPECT_NE(user_error([] { Config::parse("a.b: 1\n", "dots.yaml"); }).find("contain no '.'"),
            std::string::npos);
  EXPECT_NE(user_error([] {
              Config::parse("a: 99999999999999999999\n", "big.yaml");
            }).find("out of range"),
            std::string::npos);
  EXPECT_TRUE(Config::parse("", "empty.yaml").root().is_map());
}

TEST(ConfigOverrideTest, ValuesAreYamlTyped) {
  Config c = Config::parse("train: {steps: 10, lr: 0.001}\npolicy: {sampler: {type: euler}}\n",
                           "base.yaml");
  c.apply_override("train.steps=2000");
  c.apply_override("policy.sampler.nfe=[1,3,5]");
  c.apply_override("train.name=\"007\"");
  c.apply_override("eval.samples=4000");  // new sections are created
  EXPECT_EQ(c.at("train.steps").as_int(), 2000);
  EXPECT_DOUBLE_EQ(c.at("train.lr").as_double(), 0.001);
  EXPECT_EQ(c.at("policy.sampler.nfe").as_int_list(), (std::vector<int64_t>{1, 3, 5}));
  EXPECT_EQ(c.at("train.name").as_string(), "007");
  EXPECT_EQ(c.at("eval.samples").as_int(), 4000);
  EXPECT_EQ(c.at("policy.sampler.nfe").path(), "policy.sampler.nfe");
  EXPECT_EQ(c.at("policy.sampler.nfe")[2].path(), "policy.sampler.nfe[2]");
  EXPECT_EQ(user_error([&] { c.at("train.steps").as_string(); }),
            "command line override 'train.steps=2000': train.steps: expected string, got int "
            "2000 (quote it to make it a string)");
}

// Setting a block's type keeps its other keys: they are validated against the new plugin
// (shipped_configs_test), never dropped without a word. A whole map with another type still
// replaces the block, as in a file.
TEST(ConfigOverrideTest, MapValuesMergeAndTypeChangeKeepsTheOtherKeys) {
  Config c = Config::parse("policy:\n  objective: {type: cfm, sigma: 0.1}\n", "base.yaml");
  c.apply_override("policy.objective={sigma: 0.2}");
  EXPECT_EQ(c.at("policy.objective.type").as_string(), "cfm");
  EXPECT_DOUBLE_EQ(c.at("policy.objective.sigma").as_double(), 0.2);
  c.apply_override("policy.objective.type=fabo");
  c.apply_override("policy.objective.delta_t=0.02");
  EXPECT_EQ(c.at("policy.objective.type").as_string(), "fabo");
  EXPECT_DOUBLE_EQ(c.at("policy.objective.sigma").as_double(), 0.2);
  EXPECT_DOUBLE_EQ(c.at("policy.objective.delta_t").as_double(), 0.02);
  c.apply_override("policy.objective={type: ddpm}");
  EXPECT_EQ(c.at("policy.objective").size(), 1u);
  EXPECT_EQ(c.at("policy.objective.type").as_string(), "ddpm");
}

TEST(ConfigOverrideTest, RejectsMalformedOverrides) {
  Config c = Config::parse("train: {steps: 10}\n", "base.yaml");
  EXPECT_EQ(user_error([&] { c.apply_override("train.steps"); }),
            "command line override 'train.steps': expected KEY=VALUE (e.g. train.steps=2000)");
  EXPECT_EQ(user_error([&] { c.apply_override("=3"); }),
            "command line override '=3': expected KEY=VALUE (e.g. train.steps=2000)");
  EXPECT_EQ(user_error([&] { c.apply_override("train..steps=3"); }),
            "command line override 'train..steps=3': empty part in key path 'train..steps'");
  EXPECT_EQ(user_error([&] { c.apply_override("train.steps.x=3"); }),
            "command line override 'train.steps.x=3': train.steps is int 10, not a map, so it "
            "has no key 'x' (set by base.yaml:1: train.steps)");
  EXPECT_NE(user_error([&] { c.apply_override("train.nfe=[1,"); }).find("invalid YAML"),
            std::string::npos);
  EXPECT_NE(user_error([&] { c.apply_override("train.nfe[0]=1"); }).find("set the whole list"),
            std::string::npos);
}

TEST(ConfigMergeTest, DeepMergesMapsAndReplacesTheRest) {
  Config base = Config::parse(
      "train: {steps: 10, lr: 0.1, nested: {a: 1, b: 2}}\nnfe: [1, 2]\n"
      "policy: {objective: {type: cfm, sigma: 0.1}, sampler: {type: euler, nfe: 5}}\n",
      "a.yaml");
  Config over = Config::parse(
      "train: {steps: 20, nested: {b: 3}}\nnfe: [7]\n"
      "policy: {objective: {type: fabo}, sampler: {nfe: 1}}\n",
      "b.yaml");
  ConfigNode merged = base.root();
  merge_config(merged, over.root());
  Config c;
  c.mutable_root() = merged;
  EXPECT_EQ(c.at("train.steps").as_int(), 20);
  EXPECT_DOUBLE_EQ(c.at("train.lr").as_double(), 0.1);
  EXPECT_EQ(c.at("train.nested.a").as_int(), 1);
  EXPECT_EQ(c.at("train.nested.b").as_int(), 3);
  EXPECT_EQ(c.at("nfe").as_int_list(), std::vector<int64_t>{7});
  EXPECT_FALSE(c.at("policy.objective").has("sigma"));
  EXPECT_EQ(c.at("policy.sampler.type").as_string(), "euler");
  EXPECT_EQ(c.at("policy.sampler.nfe").as_int(), 1);
  EXPECT_EQ(c.at("policy.sampler.nfe").origin(), "b.yaml");
  EXPECT_EQ(c.at("policy.sampler.type").origin(), "a.yaml");
  EXPECT_EQ(c.at("train.nested.b").path(), "train.nested.b");
}

TEST_F(ConfigFilesTest, ComposesDefaultsInOrder) {
  write("configs/base/train.yaml", "train: {steps: 100, lr: 0.001, seed: 0}\n");
  write("configs/base/fast.yaml", "train: {steps: 5}\n");
  write("configs/policies/cfm.yaml",
        "defaults: [base/train]\npolicy: {objective: {type: cfm}}\ntrain: {seed: 3}\n");
  write("configs/experiments/exp.yaml",
        "defaults:\n  - policies/cfm\n  - base/fast.yaml\n  - ../base/train.yaml\n"
        "train: {lr: 0.01}\nname: exp\n");
  // ../base/train.yaml comes last among the defaults, so its steps and seed win over the
  // earlier entries; the file itself wins over all of them.
  Config c = Config::load("configs/experiments/exp.yaml");
  EXPECT_EQ(c.at("train.steps").as_int(), 100);
  EXPECT_EQ(c.at("train.seed").as_int(), 0);
  EXPECT_DOUBLE_EQ(c.at("train.lr").as_double(), 0.01);
  EXPECT_EQ(c.at("policy.objective.type").as_string(), "cfm");
  EXPECT_FALSE(c.root().has("defaults"));
  EXPECT_EQ(c.at("train.lr").origin(), "configs/experiments/exp.yaml");
  EXPECT_EQ(c.at("train.lr").line(), 5);
  EXPECT_EQ(c.at("policy.objective.type").origin(), "configs/policies/cfm.yaml");
  EXPECT_EQ(c.sources(),
            (std::vector<std::string>{"configs/base/train.yaml", "configs/policies/cfm.yaml",
                                      "configs/base/fast.yaml", "configs/base/train.yaml",
                                      "configs/experiments/exp.yaml"}));

  Config fast = Config::load("configs/experiments/exp.yaml", {"train.steps=7"});
  EXPECT_EQ(fast.at("train.steps").as_int(), 7);
}

TEST_F(ConfigFilesTest, ConfigGroupsReplaceTheExperimentsDefaultForTheirFolder) {
  write("configs/tasks/lift.yaml", "task: {type: lift}\ndata: {path: lift.hdf5}\n");
  write("configs/tasks/stack.yaml", "task: {type: stack}\n");
  write("configs/policies/fast.yaml", "policy: {objective: {type: fabo}}\n");
  write("configs/policies/slow.yaml", "policy: {objective: {type: ddpm}}\n");
  write("configs/experiments/exp.yaml",
        "defaults: [tasks/lift, policies/fast]\ntrain: {steps: 3}\n");
  const Config chosen =
      Config::load("configs/experiments/exp.yaml", {"task=stack", "policy=slow", "train.steps=4"});
  EXPECT_EQ(chosen.at("task.type").as_string(), "stack");
  EXPECT_EQ(chosen.at("policy.objective.type").as_string(), "ddpm");
  EXPECT_EQ(chosen.at("train.steps").as_int(), 4);
  // The replaced file contributes nothing (lift's data section is gone).
  EXPECT_EQ(chosen.find("data"), nullptr);
  EXPECT_EQ(chosen.sources(),
            (std::vector<std::string>{"configs/tasks/stack.yaml", "configs/policies/slow.yaml",
                                      "configs/experiments/exp.yaml",
                                      "command line override 'train.steps=4'"}));
  // A group the experiment has no default for is appended; a map value is an ordinary override.
  write("configs/experiments/bare.yaml", "train: {steps: 3}\n");
  EXPECT_EQ(
      Config::load("configs/experiments/bare.yaml", {"task=lift"}).at("task.type").as_string(),
      "lift");
  EXPECT_EQ(Config::load("configs/experiments/exp.yaml", {"task={type: toy_mixture}"})
                .at("task.type")
                .as_string(),
            "toy_mixture");
  // An unknown name fails naming the override and the nearest file.
  const std::string message =
      user_error([] { Config::load("configs/experiments/exp.yaml", {"task=stak"}); });
  EXPECT_EQ(
      message.rfind("command line override 'task=stak': config file 'tasks/stak' not found", 0), 0u)
      << message;
  EXPECT_NE(message.find("did you mean tasks/stack?"), std::string::npos) << message;
}

// Group defaults: every file of the composition may choose a group; the including file's
// choice wins over an included file's, the command line over both, and each group's file is
// merged once.
TEST_F(ConfigFilesTest, GroupChoicesOfIncludedFilesAreDefaults) {
  write("configs/tasks/a.yaml", "task: {type: a}\nonly_a: 1\n");
  write("configs/tasks/b.yaml", "task: {type: b}\n");
  write("configs/tasks/c.yaml", "task: {type: c}\n");
  write("configs/obs/state.yaml", "obs_kind: state\n");
  write("configs/networks/net_state.yaml", "net: state\n");
  write("configs/policies/p.yaml", "defaults: [\"../networks/net_${obs}\"]\n");
  write("configs/experiments/inner.yaml", "defaults: [tasks/a, obs/state, policies/p]\n");
  write("configs/experiments/outer.yaml", "defaults: [experiments/inner, tasks/b]\n");
  const Config outer = Config::load("configs/experiments/outer.yaml");
  EXPECT_EQ(outer.at("task.type").as_string(), "b");
  EXPECT_EQ(outer.find("only_a"), nullptr);  // a was never merged
  EXPECT_EQ(outer.at("net").as_string(), "state");
  EXPECT_EQ(outer.at("obs_kind").as_string(), "state");
  EXPECT_EQ(Config::load("configs/experiments/outer.yaml", {"task=c"}).at("task.type").as_string(),
            "c");
  EXPECT_EQ(Config::load("configs/experiments/inner.yaml").at("task.type").as_string(), "a");
}

// `${obs}` in a defaults entry is the obs group's choice: the experiment's default, or the
// command line's; without a choice, or for a name that is no group, the entry's line says so.
TEST_F(ConfigFilesTest, DefaultsEntriesNameAGroupsChoice) {
  write("configs/networks/equi_state.yaml", "policy: {encoder: {type: state_equi}}\n");
  write("configs/networks/equi_image.yaml", "policy: {encoder: {type: image_equi}}\n");
  // Quoted in a flow list, where braces are YAML's own; a block list needs no quotes.
  write("configs/policies/flow.yaml", "defaults: [\"../networks/equi_${obs}\"]\nname: flow\n");
  write("configs/obs/state.yaml", "{}\n");
  write("configs/obs/image.yaml", "data: {cameras: [agentview]}\n");
  write("configs/experiments/exp.yaml", "defaults: [obs/state, policies/flow]\n");
  const Config state = Config::load("configs/experiments/exp.yaml");
  EXPECT_EQ(state.at("policy.encoder.type").as_string(), "state_equi");
  EXPECT_EQ(state.find("data"), nullptr);
  const Config image = Config::load("configs/experiments/exp.yaml", {"obs=image"});
  EXPECT_EQ(image.at("policy.encoder.type").as_string(), "image_equi");
  EXPECT_EQ(image.at("data.cameras").as_string_list(), std::vector<std::string>{"agentview"});

  write("configs/experiments/no_obs.yaml", "defaults: [policies/flow]\n");
  EXPECT_EQ(user_error([] { Config::load("configs/experiments/no_obs.yaml"); }),
            "configs/policies/flow.yaml:1: defaults[0]: '../networks/equi_${obs}' needs a "
            "choice of the config group 'obs': give obs=NAME on the command line, or obs/NAME "
            "in the defaults of the experiment or of a file it includes");
  EXPECT_EQ(Config::load("configs/experiments/no_obs.yaml", {"obs=state"})
                .at("policy.encoder.type")
                .as_string(),
            "state_equi");
  write("configs/policies/typo.yaml", "defaults:\n  - ../networks/equi_${obz}\n");
  EXPECT_NE(user_error([] {
              Config::load("configs/policies/typo.yaml");
            }).find("'${obz}' is not a config group"),
            std::string::npos);
  // Malformed interpolations fail at their entry; a name used twice is replaced twice.
  for (const char* entry : {"../networks/equi_${obs", "../networks/${}", "../networks/${${obs}}"}) {
    write("configs/policies/bad.yaml", std::string("defaults:\n  - \"") + entry + "\"\n");
    const std::string message =
        user_error([] { Config::load("configs/policies/bad.yaml", {"obs=state"}); });
    EXPECT_EQ(message.rfind("configs/policies/bad.yaml:2: defaults[0]: ", 0), 0u) << message;
  }
  write("configs/networks/state_state.yaml", "policy: {encoder: {type: twice}}\n");
  write("configs/policies/twice.yaml", "defaults: [\"../networks/${obs}_${obs}\"]\n");
  EXPECT_EQ(Config::load("configs/policies/twice.yaml", {"obs=state"})
                .at("policy.encoder.type")
                .as_string(),
            "twice");
}

TEST_F(ConfigFilesTest, MissingFilesNameThePathAndTheIncludingFile) {
  EXPECT_EQ(user_error([] { Config::load("configs/nope.yaml"); }),
            "configs/nope.yaml: config file not found");
  write("configs/base/train.yaml", "train: {steps: 1}\n");
  write("configs/experiments/exp.yaml", "defaults: [base/train, base/trian]\n");
  std::string message = user_error([] { Config::load("configs/experiments/exp.yaml"); });
  EXPECT_EQ(message.rfind("configs/experiments/exp.yaml:1: defaults[1]: config file "
                          "'base/trian' not found (looked in configs/experiments, configs",
                          0),
            0u)
      << message;
  EXPECT_NE(message.find("did you mean base/train?"), std::string::npos) << message;

  write("configs/experiments/bad.yaml", "defaults: base/train\n");
  EXPECT_EQ(user_error([] { Config::load("configs/experiments/bad.yaml"); }),
            "configs/experiments/bad.yaml:1: defaults: expected a list of config files such as "
            "[base/train], got string 'base/train'");
}

TEST_F(ConfigFilesTest, DetectsIncludeCycles) {
  write("configs/a.yaml", "defaults: [b]\nx: 1\n");
  write("configs/b.yaml", "defaults: [a]\ny: 1\n");
  std::string message = user_error([] { Config::load("configs/a.yaml"); });
  EXPECT_NE(message.find("cycle: configs/a.yaml -> configs/b.yaml -> configs/a.yaml"),
            std::string::npos)
      << message;
}

TEST_F(ConfigFilesTest, DumpLoadsBackToTheSameConfig) {
  write("configs/base/train.yaml", "train: {steps: 100, lr: 1e-4, tags: [a, \"1\"]}\n");
  write("configs/exp.yaml",
        "defaults: [base/train]\n"
        "name: \"yes\"\n"
        "weird: \"a: b # c\"\n"
        "empty_string: \"\"\n"
        "number_like: \"1e3\"\n"
        "nothing: null\n"
        "nested: {list_of_maps: [{a: 1}, {b: [2.5, .inf]}], empty_map: {}, empty_list: []}\n"
        "policy: {objective: {type: fabo, delta_t: 0.01}}\n");
  Config c = Config::load("configs/exp.yaml", {"train.steps=2000", "policy.sampler.nfe=[1,3,5]"});
  std::string yaml = c.to_yaml({"resolved from configs/exp.yaml"});
  EXPECT_EQ(yaml.rfind("# resolved from configs/exp.yaml\n", 0), 0u);
  EXPECT_EQ(yaml.find("defaults"), std::string::npos);
  EXPECT_NE(yaml.find("nfe: [1, 3, 5]"), std::string::npos) << yaml;

  c.save("resolved.yaml");
  Config again = Config::load("resolved.yaml");
  EXPECT_TRUE(again.root().same_value(c.root())) << yaml << "\n---\n" << again.to_yaml();
  EXPECT_EQ(again.at("name").as_string(), "yes");
  EXPECT_EQ(again.at("number_like").as_string(), "1e3");
  EXPECT_EQ(again.at("weird").as_string(), "a: b # c");
  EXPECT_EQ(again.at("train.steps").as_int(), 2000);
  EXPECT_EQ(again.to_yaml(), c.to_yaml());  // a fixed point
}

TEST(ConfigNodeTest, BuildsAndDumpsProgrammatically) {
  Config c;
  ConfigNode train = ConfigNode::map();
  train.set("steps", ConfigNode::from_int(10));
  train.set("lr", ConfigNode::from_double(1.0));
  train.set("name", ConfigNode::from_string("true"));
  train.set("nfe", ConfigNode::from_param(std::vector<int64_t>{1, 2}));
  c.mutable_root().set("train", train);
  EXPECT_EQ(c.at("train.nfe")[1].path(), "train.nfe[1]");
  Config again = Config::parse(c.to_yaml(), "dump");
  EXPECT_TRUE(again.root().same_value(c.root())) << c.to_yaml();
  EXPECT_EQ(again.at("train.lr").kind(), ConfigNode::Kind::kDouble);
  EXPECT_EQ(again.at("train.name").kind(), ConfigNode::Kind::kString);
}

}  // namespace
}  // namespace efflow
