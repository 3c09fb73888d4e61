// The `efflow plugins` and `efflow config` commands, run as a user would run them.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct CommandResult {
  int exit_code = -1;
  std::string out;
  std::string err;
  std::string table;  // out, squeezed
};

std::string slurp(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs of spaces as one, so table checks do not depend on column widths.
std::string squeeze(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == ' ' && !out.empty() && out.back() == ' ') continue;
    out += c;
  }
  return out;
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("efflow_cli_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs `efflow ARGS` with the fixture plugins of `fixtures` (a folder of
  // tests/plugin_fixtures) on EFFLOW_PLUGIN_PATH, from the source tree.
  CommandResult efflow(const std::string& args, const std::string& fixtures = "good") {
    // test_widget is the fixtures' own kind, which efflow accepts only when told to.
    std::string command =
        "cd " EFFLOW_SOURCE_DIR
        " && EFFLOW_PLUGIN_KINDS=test_widget EFFLOW_PLUGIN_PATH=" EFFLOW_FIXTURE_PLUGIN_DIR "/" +
        fixtures + " " EFFLOW_EXE " " + args + " >" + (dir_ / "out").string() + " 2>" +
        (dir_ / "err").string();
    int status = std::system(command.c_str());
    CommandResult run;
    run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    run.out = slurp(dir_ / "out");
    run.table = squeeze(run.out);
    run.err = slurp(dir_ / "err");
    return run;
  }
  fs::path dir_;
};

TEST_F(CliTest, PluginsListsKindNameVersionAndLibrary) {
  CommandResult run = efflow("plugins --kind test_widget");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("KIND"), std::string::npos) << run.out;
  const std::string library =
      fs::canonical(EFFLOW_FIXTURE_PLUGIN_DIR "/good/efflow_plugin_test_widgets.so").string();
  EXPECT_NE(run.table.find("KIND NAME VERSION LIBRARY\n"), std::string::npos) << run.out;
  EXPECT_NE(run.table.find("test_widget adder 1.2.3 " + library), std::string::npos) << run.out;
  EXPECT_NE(run.table.find("test_widget multiplier 1.2.3 " + library), std::string::npos)
      << run.out;
}

TEST_F(CliTest, DescribeListsEveryParameter) {
  for (const std::string name : {"adder", "test_widget/adder"}) {
    CommandResult run = efflow("plugins describe " + name);
    ASSERT_EQ(run.exit_code, 0) << run.err;
    EXPECT_NE(run.out.find("test_widget/adder: adds offset * repeat"), std::string::npos);
    EXPECT_NE(run.table.find(" offset double 1.0 added to the input, repeat times\n"),
              std::string::npos)
        << run.out;
    EXPECT_NE(run.table.find(" repeat int 1 how often"), std::string::npos) << run.out;
    EXPECT_NE(run.table.find(" enabled bool true false: the identity"), std::string::npos);
    EXPECT_NE(run.table.find(" weights double list [1.0, 2.0] summed"), std::string::npos);
    EXPECT_NE(run.table.find(" tags string list [] counted"), std::string::npos) << run.out;
  }
}

TEST_F(CliTest, DescribeShowsDeclaredRangesAndChoices) {
  CommandResult run = efflow("plugins describe fabo");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.table.find("NAME TYPE DEFAULT ALLOWED DOC\n"), std::string::npos) << run.out;
  EXPECT_NE(run.table.find(" form string reference one of 'reference', 'paper' 'reference' ("),
            std::string::npos)
      << run.out;
  EXPECT_NE(run.table.find(" delta_t double 0.01 (0.0, 1.0) time step"), std::string::npos)
      << run.out;
  EXPECT_NE(run.table.find(" lambda_scale double 1.0 >= 0.0 scale"), std::string::npos) << run.out;
}

TEST_F(CliTest, DescribeUnknownNameFailsWithHintAndExitCode2) {
  CommandResult run = efflow("plugins describe addr");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_EQ(run.err,
            "efflow: error: unknown plugin 'addr' (did you mean test_widget/adder?); "
            "`efflow plugins` lists them\n");
  run = efflow("plugins describe objective/adder");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("unknown objective 'adder'"), std::string::npos) << run.err;
}

TEST_F(CliTest, ConfigPrintsResolvedYamlThatLoadsAgain) {
  // A fragment (no task or policy): printed as it is with --no-check.
  CommandResult run =
      efflow("config configs/base/default.yaml train.steps=2000 eval.nfe=[1,3] --no-check");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(run.out.rfind("# efflow resolved config of configs/base/default.yaml\n", 0), 0u)
      << run.out;
  EXPECT_NE(run.out.find("# override: train.steps=2000\n"), std::string::npos);
  EXPECT_NE(run.out.find("  steps: 2000\n"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("  nfe: [1, 3]\n"), std::string::npos) << run.out;
  EXPECT_EQ(run.out.find("defaults"), std::string::npos) << run.out;

  // The printed config is complete: printing it again gives the same text (bar the header).
  std::ofstream(dir_ / "resolved.yaml") << run.out;
  CommandResult again = efflow("config " + (dir_ / "resolved.yaml").string() + " --no-check");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  auto body = [](const std::string& s) { return s.substr(s.find("\ntrain:")); };
  EXPECT_EQ(body(again.out), body(run.out));
}

// --defaults prints what a run directory's config.yaml holds: FABO's parameters that
// toy_fabo leaves out, and a text that prints again as itself.
TEST_F(CliTest, ConfigWithDefaultsListsThePluginsDefaults) {
  const std::string fabo = std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/toy_fabo.yaml";
  CommandResult plain = efflow("config " + fabo);
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_EQ(plain.out.find("lambda_scale"), std::string::npos) << plain.out;
  CommandResult full = efflow("config " + fabo + " --defaults");
  ASSERT_EQ(full.exit_code, 0) << full.err;
  EXPECT_NE(full.out.find("    lambda_scale: 1.0\n"), std::string::npos) << full.out;
  EXPECT_NE(full.out.find("    delta_t: 0.01\n"), std::string::npos) << full.out;
  EXPECT_NE(full.out.find("  grad_clip_norm: 0.0\n"), std::string::npos) << full.out;
  std::ofstream(dir_ / "full.yaml") << full.out;
  CommandResult again = efflow("config " + (dir_ / "full.yaml").string() + " --defaults");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  auto body = [](const std::string& s) { return s.substr(s.find("\ntrain:")); };
  EXPECT_EQ(body(again.out), body(full.out));
  CommandResult fragment = efflow("config " + fabo + " --defaults --no-check");
  EXPECT_EQ(fragment.exit_code, 2);
  EXPECT_NE(fragment.err.find("--defaults"), std::string::npos) << fragment.err;
}

// `efflow config` validates as train does before printing: a typo'd key, an empty eval.nfe
// and an unknown task are exit 2 naming the key; --no-check prints a fragment as it is.
TEST_F(CliTest, ConfigValidatesAsTrainDoes) {
  const std::string toy = std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/toy_cfm.yaml";
  const std::string sim = std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml";
  CommandResult run = efflow("config " + toy + " train.setps=100");
  EXPECT_EQ(run.exit_code, 2) << run.out;
  EXPECT_NE(run.err.find("train.setps"), std::string::npos) << run.err;
  run = efflow("config " + toy + " train.setps=100 --no-check");
  EXPECT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("setps: 100"), std::string::npos) << run.out;
  run = efflow("config " + sim + " 'eval.nfe=[]'");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("eval.nfe: expected at least one NFE"), std::string::npos) << run.err;
  run = efflow("config " + sim + " 'task={type: nosuch}'");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("nosuch"), std::string::npos) << run.err;
  // Checks across keys of the train section, which used to surface only when training began.
  run = efflow("config " + toy + " train.batch_size=4 train.data_parallel=5");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("train.data_parallel: expected at most"), std::string::npos) << run.err;
  run = efflow("config " + toy + " train.steps=100 train.schedule_steps=50");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("train.schedule_steps"), std::string::npos) << run.err;
  run = efflow("config " + std::string(EFFLOW_SOURCE_DIR) + "/configs/base/train.yaml");
  EXPECT_EQ(run.exit_code, 2);
  run = efflow("config " + std::string(EFFLOW_SOURCE_DIR) + "/configs/base/train.yaml --no-check");
  EXPECT_EQ(run.exit_code, 0) << run.err;
}

TEST_F(CliTest, ConfigErrorsAreOneLineWithExitCode2) {
  CommandResult run = efflow("config configs/base/nope.yaml");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_EQ(run.err, "efflow: error: configs/base/nope.yaml: config file not found\n");

  run = efflow("config configs/base/train.yaml train.steps");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_EQ(run.err,
            "efflow: error: command line override 'train.steps': expected KEY=VALUE (e.g. "
            "train.steps=2000)\n");

  run = efflow("config");  // a command-line mistake is one line and exit code 2 too
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_EQ(run.err, "efflow: error: file is required (see efflow --help)\n");

  std::ofstream(dir_ / "bad.yaml") << "defaults: [base/trian]\n";
  run = efflow("config " + (dir_ / "bad.yaml").string());
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("bad.yaml:1: defaults[0]: config file 'base/trian' not found"),
            std::string::npos)
      << run.err;
  EXPECT_NE(run.err.find("did you mean base/train?"), std::string::npos) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
}

TEST_F(CliTest, AnUnknownSubcommandIsNamedWithTheValidOnes) {
  CommandResult run = efflow("frobnicate");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_EQ(run.err.rfind("efflow: error: unknown subcommand 'frobnicate'; expected one of: ", 0),
            0u)
      << run.err;
  for (const std::string name : {"train", "eval", "plugins", "config", "sweep", "report"}) {
    EXPECT_NE(run.err.find(name), std::string::npos) << name << ": " << run.err;
  }
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
  run = efflow("--threads 1 evl x");  // an option and its value before the typo
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("unknown subcommand 'evl' (did you mean eval?)"), std::string::npos)
      << run.err;
  run = efflow("");  // nothing at all still says a subcommand is required
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("A subcommand is required"), std::string::npos) << run.err;
}

// `efflow report` on run directories: --out is required, --loss-below is TERM=LEVEL, and a
// folder that is neither a run nor a sweep is named; one line, exit 2, no report folder.
TEST_F(CliTest, ReportRefusesBadInputInOneLine) {
  const fs::path run = dir_ / "run";
  fs::create_directories(run);
  std::ofstream(run / "config.yaml") << "train: {steps: 100, seed: 0}\n";
  std::ofstream(run / "metrics.jsonl") << R"({"step":100,"loss":0.1,"data":0.2,"elapsed_s":1})"
                                       << "\n";
  const std::string out = (dir_ / "report").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"report " + run.string(),
       "efflow: error: --out: required when the directories are training runs, not one sweep "
       "directory (the report folder to write)\n"},
      {"report " + run.string() + " --out " + out + " --loss-below data",
       "efflow: error: --loss-below 'data': expected TERM=LEVEL, e.g. data=0.15\n"},
      {"report " + run.string() + " --out " + out + " --loss-below nope=1",
       "efflow: error: report: no run logged a loss term 'nope' (logged: data, loss)\n"},
      {"report " + run.string() + " " + dir_.string() + " --out " + out,
       "efflow: error: '" + dir_.string() +
           "': not a run directory of efflow train or a sweep directory (expected config.yaml "
           "and metrics.jsonl, or sweep.json, in it)\n"}};
  for (const auto& [args, expected] : cases) {
    const CommandResult r = efflow(args);
    EXPECT_EQ(r.exit_code, 2) << args;
    EXPECT_EQ(r.err, expected) << args;
    EXPECT_FALSE(fs::exists(out)) << args;
  }
  const CommandResult ok = efflow("report " + run.string() + " --out " + out);
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_TRUE(fs::exists(fs::path(out) / "report.md"));
}

TEST_F(CliTest, PluginsRefusesAnUnknownKindListingTheKnownOnes) {
  CommandResult run = efflow("plugins --kind nope");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_EQ(run.err,
            "efflow: error: --kind: unknown plugin kind 'nope'; known kinds: encoder, objective, "
            "sampler, task, test_widget, toy_task, velocity_field\n");
  run = efflow("plugins --kind objectve");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("'objectve' (did you mean objective?)"), std::string::npos) << run.err;
  EXPECT_EQ(efflow("plugins --kind objective").exit_code, 0);
}

TEST_F(CliTest, CountOptionsAreCheckedAlikeNamingTheOption) {
  // Checked while the command line is parsed, before the run directory is even looked at.
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"eval RUN --nfe 1,",
       "--nfe: expected comma-separated integers in [1, 10000] (e.g. 1,2,5), "
       "got '1,' (an empty element)"},
      {"eval RUN --nfe 1,,2", "--nfe: expected comma-separated integers in [1, 10000]"},
      {"eval RUN --nfe 0", "--nfe: expected an integer in [1, 10000], got '0'"},
      {"eval RUN --nfe 2,20000", "--nfe: expected an integer in [1, 10000], got '20000'"},
      {"eval RUN --nfe x", "--nfe: expected an integer in [1, 10000], got 'x'"},
      {"eval RUN --episodes 0", "--episodes: expected an integer in [1, 100000], got '0'"},
      {"eval RUN --episodes -5", "--episodes: expected an integer in [1, 100000], got '-5'"},
      {"eval RUN --samples 0", "--samples: expected an integer in [1, 1000000], got '0'"},
      {"eval RUN --samples -5", "--samples: expected an integer in [1, 1000000], got '-5'"},
      {"eval RUN --samples 1e11", "--samples: expected an integer in [1, 1000000], got '1e11'"},
      {"eval RUN --samples 100000000000",
       "--samples: expected an integer in [1, 1000000], got '100000000000'"},
      {"eval RUN --projections 0", "--projections: expected an integer in [1, 100000], got '0'"},
      {"eval RUN --workers -1", "--workers: expected an integer in [1, 1024], got '-1'"},
      {"eval RUN --seed -1", "--seed: expected an integer >= 0, got '-1'"},
      {"--threads -3 plugins", "--threads: expected an integer in [0, 1024], got '-3'"},
      {"--threads 100000 plugins", "--threads: expected an integer in [0, 1024], got '100000'"},
      {"sweep x.yaml --jobs 0", "--jobs: expected an integer in [1, 1024], got '0'"},
      {"sweep run-job DIR --index -1", "--index: expected an integer in [0, 2147483647], got '-1'"},
  };
  for (const auto& [args, expected] : cases) {
    CommandResult run = efflow(args);
    EXPECT_EQ(run.exit_code, 2) << args << ": " << run.err;
    EXPECT_EQ(run.err.rfind("efflow: error: " + expected, 0), 0u) << args << ": " << run.err;
    EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << args << ": " << run.err;
  }
}

TEST_F(CliTest, OutOfRangeNumbersAndSecondDocumentsAreRefusedWithExitCode2) {
  CommandResult run = efflow("config configs/base/default.yaml train.lr=1.0e999");
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_EQ(run.err.rfind("efflow: error: command line override 'train.lr=1.0e999': train.lr: "
                          "number 1.0e999 is out of range for a double",
                          0),
            0u)
      << run.err;
  std::ofstream(dir_ / "two.yaml") << "defaults: [base/default]\n---\ntrain: {steps: 5}\n";
  run = efflow("config " + (dir_ / "two.yaml").string());
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("two.yaml:2: a second YAML document starts here"), std::string::npos)
      << run.err;
}

// Counts and sizes have upper bounds (a run of INT64_MAX steps, a layer 1e11 wide), NFE lists
// lower ones, and the run name cannot leave runs/: refused at validation, naming the key.
TEST_F(CliTest, HugeCountsZeroNfeAndEscapingNamesAreRefusedAtTheirKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"train.steps=9223372036854775807", "train.steps: expected an int in [1, 1000000000]"},
      {"train.batch_size=100000000000", "train.batch_size: expected an int in [1, 65536]"},
      {"'policy.velocity_field.hidden_dims=[100000000000]'",
       "policy.velocity_field.hidden_dims[0]: expected an int in [1, 65536]"},
      {"'eval.nfe=[0]'", "eval.nfe[0]: expected an int in [1, 10000]"},
      {"eval.samples=100000000000", "eval.samples: expected an int in [1, 1000000]"},
      {"name=../../x", "name: expected a plain name for a folder"},
      {"name=/tmp/x", "name: expected a plain name for a folder"},
  };
  for (const auto& [override_text, expected] : cases) {
    const CommandResult run =
        efflow("config configs/experiments/toy_cfm.yaml " + override_text + " --check");
    EXPECT_EQ(run.exit_code, 2) << override_text << ": " << run.err;
    EXPECT_NE(run.err.find(expected), std::string::npos) << run.err;
    EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
  }
}

TEST_F(CliTest, APluginWhoseFactoryThrowsIsBadInputNamingItsLibrary) {
  const std::string library =
      fs::canonical(EFFLOW_FIXTURE_PLUGIN_DIR "/hostile/efflow_plugin_hostile_widgets.so").string();
  CommandResult run = efflow(
      "train configs/experiments/toy_cfm.yaml 'policy.objective={type: "
      "throwing}' train.steps=1 --out " +
          (dir_ / "run").string(),
      "hostile");
  EXPECT_EQ(run.exit_code, 2) << run.err;
  EXPECT_EQ(run.err,
            "efflow: error: command line override 'policy.objective={type: throwing}': "
            "policy.objective: plugin objective/throwing (library " +
                library + ") failed to construct: boom\n");
}

// A plugin objective whose loss() throws or returns something that is not a scalar total stops
// training with one line naming the plugin and its library, exit 2, and leaves no run folder.
TEST_F(CliTest, APluginWhoseLossBreaksItsContractIsBadInputNamingItsLibrary) {
  const std::string library =
      fs::canonical(EFFLOW_FIXTURE_PLUGIN_DIR "/hostile/efflow_plugin_hostile_widgets.so").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"loss_throws", "loss() failed: loss exploded"},
      {"loss_without_total", "loss() returned no total; expected a scalar"},
      {"loss_vector_total", "loss() returned a total of shape [3]; expected a scalar"},
  };
  for (const auto& [name, expected] : cases) {
    const fs::path out = dir_ / name;
    const CommandResult run =
        efflow("train configs/experiments/toy_cfm.yaml 'policy.objective={type: " + name +
                   "}' train.steps=2 --out " + out.string(),
               "hostile");
    EXPECT_EQ(run.exit_code, 2) << name << ": " << run.err;
    const std::string line =
        "plugin objective/" + name + " (library " + library + "): " + expected + "\n";
    ASSERT_GE(run.err.size(), line.size()) << run.err;
    EXPECT_EQ(run.err.substr(run.err.size() - line.size()), line) << run.err;
    EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
    EXPECT_FALSE(fs::exists(out)) << out;
  }
}

}  // namespace
