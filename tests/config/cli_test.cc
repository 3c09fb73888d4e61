// The `efflow plugins` and `efflow config` commands, run as a user would run them.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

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

  // Runs `efflow ARGS` with the fixture plugins on EFFLOW_PLUGIN_PATH, from the source tree.
  CommandResult efflow(const std::string& args) {
    std::string command = "cd " EFFLOW_SOURCE_DIR
                          " && EFFLOW_PLUGIN_PATH=" EFFLOW_FIXTURE_PLUGIN_DIR "/good " EFFLOW_EXE
                          " " +
                          args + " >" + (dir_ / "out").string() + " 2>" + (dir_ / "err").string();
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
  CommandResult run = efflow("config configs/base/default.yaml train.steps=2000 eval.nfe=[1,3]");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(run.out.rfind("# efflow resolved config of configs/base/default.yaml\n", 0), 0u)
      << run.out;
  EXPECT_NE(run.out.find("# override: train.steps=2000\n"), std::string::npos);
  EXPECT_NE(run.out.find("  steps: 2000\n"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("  nfe: [1, 3]\n"), std::string::npos) << run.out;
  EXPECT_EQ(run.out.find("defaults"), std::string::npos) << run.out;

  // The printed config is complete: printing it again gives the same text (bar the header).
  std::ofstream(dir_ / "resolved.yaml") << run.out;
  CommandResult again = efflow("config " + (dir_ / "resolved.yaml").string());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  auto body = [](const std::string& s) { return s.substr(s.find("\ntrain:")); };
  EXPECT_EQ(body(again.out), body(run.out));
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

}  // namespace
