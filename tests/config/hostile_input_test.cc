// Hostile input to the config layer: numbers beyond what their type holds, non-finite doubles,
// several YAML documents in one file, sizes without bounds, names that would lead out
// of the runs/ folder. Each is refused with one line naming the file:line (or the override) and
// the key.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <new>
#include <string>

#include "../support/user_error.h"
#include "efflow/config/config.h"
#include "efflow/registry/schema.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

using test_support::user_error;

const std::string kDoubleRange =
    " is out of range for a double (magnitudes from about 2.2e-308 to 1.8e308, or 0)";
const std::string kIntRange =
    " is out of range (a 64-bit int holds -9223372036854775808 to 9223372036854775807)";

TEST(NumberRangeTest, FileNumbersBeyondTheirTypeAreRefusedAtTheirKey) {
  // 1e999 used to read as 0 (std::from_chars leaves its output alone on overflow).
  EXPECT_EQ(user_error([] { Config::parse("train:\n  lr: 1.0e999\n", "exp.yaml"); }),
            "exp.yaml:2: train.lr: number 1.0e999" + kDoubleRange);
  EXPECT_EQ(user_error([] { Config::parse("x: -1e999\n", "exp.yaml"); }),
            "exp.yaml:1: x: number -1e999" + kDoubleRange);
  // So small it would be 0: a value the user did not write.
  EXPECT_EQ(user_error([] { Config::parse("x: 1e-400\n", "exp.yaml"); }),
            "exp.yaml:1: x: number 1e-400" + kDoubleRange);
  EXPECT_EQ(user_error([] { Config::parse("a: 1\nsteps: 99999999999999999999\n", "exp.yaml"); }),
            "exp.yaml:2: steps: integer 99999999999999999999" + kIntRange);
  EXPECT_EQ(user_error([] { Config::parse("x: -9223372036854775809\n", "exp.yaml"); }),
            "exp.yaml:1: x: integer -9223372036854775809" + kIntRange);
  EXPECT_EQ(user_error([] { Config::parse("x: 0x1FFFFFFFFFFFFFFFF\n", "exp.yaml"); }),
            "exp.yaml:1: x: integer 0x1FFFFFFFFFFFFFFFF" + kIntRange);
  EXPECT_EQ(user_error([] { Config::parse("eval:\n  nfe: [1,\n    1e999]\n", "exp.yaml"); }),
            "exp.yaml:3: eval.nfe[1]: number 1e999" + kDoubleRange);
  EXPECT_EQ(user_error([] { Config::parse("x: !!float 1e999\n", "exp.yaml"); }),
            "exp.yaml:1: x: number 1e999" + kDoubleRange);
}

TEST(NumberRangeTest, TheEdgesOfEachTypeAreAccepted) {
  Config c = Config::parse(
      "max: 9223372036854775807\nmin: -9223372036854775808\nbig: 1.7e308\ntiny: 1e-310\n"
      "zero: 0.0e-999\nquoted: \"1e999\"\n",
      "edges.yaml");
  EXPECT_EQ(c.at("max").as_int(), INT64_MAX);
  EXPECT_EQ(c.at("min").as_int(), INT64_MIN);
  EXPECT_DOUBLE_EQ(c.at("big").as_double(), 1.7e308);
  EXPECT_DOUBLE_EQ(c.at("tiny").as_double(), 1e-310);  // subnormal, but not 0
  EXPECT_EQ(c.at("zero").as_double(), 0.0);            // written as 0: no surprise
  EXPECT_EQ(c.at("quoted").as_string(), "1e999");
  // A string that reads like an out-of-range number stays quoted in the dump.
  EXPECT_NE(c.to_yaml().find("quoted: \"1e999\""), std::string::npos) << c.to_yaml();
  EXPECT_EQ(Config::parse(c.to_yaml(), "again.yaml").at("quoted").as_string(), "1e999");
}

TEST(NumberRangeTest, OverrideNumbersBeyondTheirTypeNameTheOverrideAndKey) {
  Config c = Config::parse("train:\n  lr: 0.1\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { c.apply_override("train.lr=1.0e999"); }),
            "command line override 'train.lr=1.0e999': train.lr: number 1.0e999" + kDoubleRange);
  EXPECT_EQ(user_error([&] { c.apply_override("train.steps=99999999999999999999"); }),
            "command line override 'train.steps=99999999999999999999': train.steps: integer "
            "99999999999999999999" +
                kIntRange);
  EXPECT_EQ(user_error([&] { c.apply_override("eval.nfe=[1,1e999]"); }),
            "command line override 'eval.nfe=[1,1e999]': eval.nfe[1]: number 1e999" + kDoubleRange);
  EXPECT_EQ(user_error([&] { c.apply_override("policy={objective: {delta_t: 1e-999}}"); }),
            "command line override 'policy={objective: {delta_t: 1e-999}}': "
            "policy.objective.delta_t: number 1e-999" +
                kDoubleRange);
  EXPECT_DOUBLE_EQ(c.at("train.lr").as_double(), 0.1);  // a refused override changes nothing
}

TEST(NumberRangeTest, ValidationRefusesNonFiniteDoubles) {
  const std::vector<ParamSpec> specs = {
      {"lr", ParamType::kDouble, 1e-3, "learning rate"},
      {"weights", ParamType::kDoubleList, std::vector<double>{1.0}, "weights"},
      {"steps", ParamType::kInt, int64_t{1}, "steps"}};
  auto refused = [&](const std::string& yaml) {
    Config c = Config::parse(yaml, "exp.yaml");
    return user_error([&] { section_params(c.at("train"), specs); });
  };
  EXPECT_EQ(refused("train:\n  lr: .inf\n"),
            "exp.yaml:2: train.lr: expected a finite number, got .inf");
  EXPECT_EQ(refused("train:\n  lr: -.Inf\n"),
            "exp.yaml:2: train.lr: expected a finite number, got -.Inf");
  EXPECT_EQ(refused("train:\n  lr: .nan\n"),
            "exp.yaml:2: train.lr: expected a finite number, got .nan");
  EXPECT_EQ(refused("train:\n  weights: [1.0, .nan]\n"),
            "exp.yaml:2: train.weights[1]: expected a finite number, got .nan");
  Config fine = Config::parse("train:\n  lr: 1.0e300\n  weights: [1, 2.5]\n", "exp.yaml");
  EXPECT_DOUBLE_EQ(section_params(fine.at("train"), specs).get_double("lr"), 1.0e300);
}

TEST(NumberRangeTest, DeclaredUpperBoundsRefuseHugeCounts) {
  // What core/train's schema declares for sizes and counts (ParamDomain's max).
  ConfigSchema train;
  train.field(
      {"steps", ParamType::kInt, int64_t{2000}, "optimiser steps", ParamDomain::between(1, 1e9)});
  Config c = Config::parse("steps: 9223372036854775807\n", "exp.yaml");
  EXPECT_EQ(user_error([&] { train.validate(c.root(), nullptr); }),
            "exp.yaml:1: steps: expected an int in [1, 1000000000], got 9223372036854775807");
}

// ---------------------------------------------------------------------------------------------

TEST(YamlDocumentsTest, ASecondDocumentIsRefusedNamingItsLine) {
  const std::string message =
      ": a second YAML document starts here; a config is one document (remove the '---' and "
      "merge the keys, or put the rest in its own file)";
  EXPECT_EQ(user_error([] { Config::parse("a: 1\n---\nb: 2\n", "multi.yaml"); }),
            "multi.yaml:2" + message);
  EXPECT_EQ(user_error([] { Config::parse("---\na: 1\n# two\n--- # more\nb: 2\n", "m.yaml"); }),
            "m.yaml:4" + message);
  // Even an empty one: it says the writer expected something after it to count.
  EXPECT_EQ(user_error([] { Config::parse("a: 1\n---\n", "m.yaml"); }), "m.yaml:2" + message);
  EXPECT_EQ(user_error([] { Config::parse("a: 1\n...\nb: 2\n", "m.yaml"); }), "m.yaml:3" + message);
  EXPECT_EQ(user_error([] { Config::parse("---\na: 1\n...\nb: 2\n", "m.yaml"); }),
            "m.yaml:4" + message);
  Config c;
  EXPECT_EQ(user_error([&] { c.apply_override("a=1\n---\n2"); }),
            "command line override 'a=1\n---\n2'" + message);
  // One document, with its optional markers, is fine.
  EXPECT_EQ(Config::parse("---\na: 1\n...\n", "one.yaml").at("a").as_int(), 1);
  EXPECT_TRUE(Config::parse("", "empty.yaml").root().is_map());
}

// yaml-cpp 0.7 loops forever counting the documents of a lone "," (LoadAll), and reads it as an
// empty document otherwise: it is malformed YAML, refused at once (found by fuzz_config).
TEST(YamlDocumentsTest, StrayFlowCharactersAreInvalidYamlNotAnEndlessLoop) {
  for (const char* text : {",", ",2", ",\x12@", "]"}) {
    const std::string message = user_error([&] { Config::parse(text, "stray.yaml"); });
    EXPECT_EQ(message.rfind("stray.yaml:1:", 0), 0u) << text << ": " << message;
    EXPECT_NE(message.find("invalid YAML"), std::string::npos) << text << ": " << message;
  }
}

// Strings are written back into config.yaml too; malformed UTF-8 would come back as other bytes
// (found by fuzz_config), so it is refused at its key. Well-formed UTF-8 reads back the same.
TEST(ValueCharactersTest, MalformedUtf8IsRefusedAndUnicodeRoundTrips) {
  EXPECT_EQ(user_error([] { Config::parse("name: caf\xc3\n", "u.yaml"); }),
            "u.yaml:1: name: expected UTF-8 text, found a malformed sequence (byte 0xc3 at "
            "offset 3)");
  EXPECT_NE(user_error([] { Config::parse("a: [x, \"\xff\"]\n", "u.yaml"); }).find("a[1]"),
            std::string::npos);
  // Overlong "/" and a UTF-16 surrogate are malformed as well.
  EXPECT_NE(user_error([] { Config::parse("a: \xc0\xaf\n", "u.yaml"); }).find("0xc0"),
            std::string::npos);
  EXPECT_NE(user_error([] { Config::parse("a: \xed\xa0\x80\n", "u.yaml"); }).find("0xed"),
            std::string::npos);
  const Config ok =
      Config::parse("name: \"caf\xc3\xa9 \xe2\x86\x92 \xf0\x9f\xa4\x96\"\n", "ok.yaml");
  EXPECT_EQ(ok.at("name").as_string(), "caf\xc3\xa9 \xe2\x86\x92 \xf0\x9f\xa4\x96");
  EXPECT_TRUE(Config::parse(ok.to_yaml(), "again.yaml").root().same_value(ok.root()));
}

// yaml-cpp takes the text's encoding from its first bytes: an override value starting with a
// NUL was read as UTF-16 and came back as other text, and a carriage return inside a string was
// written back as a line break (both found by fuzz_override). Config text is UTF-8 without NULs,
// and strings hold no control characters but tab and newline; CRLF line endings stay fine.
TEST(ValueCharactersTest, NulBytesAndControlCharactersAreRefused) {
  EXPECT_EQ(user_error([] { Config::parse(std::string("a: 1\nb: x\0y\n", 12), "n.yaml"); }),
            "n.yaml:2:5: invalid YAML: expected UTF-8 text, found byte 0x00");
  EXPECT_EQ(user_error([] {
              Config::parse(
                  "\xff\xfe"
                  "a: 1\n",
                  "bom.yaml");
            }),
            "bom.yaml:1:1: invalid YAML: expected UTF-8 text, found byte 0xff");
  Config c;
  EXPECT_NE(user_error([&] {
              c.apply_override(
                  std::string("k=\0\x10"
                              "05",
                              6));
            }).find("expected UTF-8 text, found byte 0x00"),
            std::string::npos);
  EXPECT_EQ(user_error([&] { c.apply_override("name=.\r"); }),
            "command line override 'name=.\\x0d': name: expected printable text, found a "
            "control byte 0x0d");
  EXPECT_NE(user_error([] {
              Config::parse("a: \"x\\u0007y\"\n", "bel.yaml");
            }).find("bel.yaml:1: a: expected printable text, found a control byte 0x07"),
            std::string::npos);
  const Config crlf = Config::parse("a: 1\r\nname: x\r\nlist: [p, q]\r\n", "crlf.yaml");
  EXPECT_EQ(crlf.at("name").as_string(), "x");
  EXPECT_EQ(crlf.at("a").as_int(), 1);
  const Config tabs = Config::parse("note: \"a\\tb\"\ntext: |\n  one\n  two\n", "t.yaml");
  EXPECT_EQ(tabs.at("note").as_string(), "a\tb");
  EXPECT_TRUE(Config::parse(tabs.to_yaml(), "again.yaml").root().same_value(tabs.root()));
}

// Keys are written back into config.yaml: control bytes, spaces and bytes beyond ASCII would
// not read back as the same key (fuzz_config found a tab), so they are refused, escaped in the
// message so that it stays one line; and the dump of what is accepted reloads the same.
TEST(KeyCharactersTest, KeysThatWouldNotReadBackAreRefused) {
  EXPECT_EQ(user_error([] { Config::parse("\"kernel_\\x01\\tze\": 3\n", "k.yaml"); }),
            "k.yaml:1: key 'kernel_\\x01\\x09ze': keys are printable ASCII without spaces "
            "(found byte 0x01)");
  EXPECT_NE(user_error([] { Config::parse("\"a b\": 1\n", "k.yaml"); }).find("found byte 0x20"),
            std::string::npos);
  EXPECT_NE(user_error([] { Config::parse("caf\xc3\xa9: 1\n", "k.yaml"); }).find("0xc3"),
            std::string::npos);
  Config c;
  // (A command line cannot hold a NUL byte; a tab or \x01 it can.)
  const std::string message = user_error([&] {
    c.apply_override(
        "t\x01"
        "al=1");
  });
  EXPECT_NE(message.find("key 't\\x01al': keys are printable ASCII without spaces (found byte "
                         "0x01)"),
            std::string::npos)
      << message;
  const Config ok = Config::parse("a_b-c: {d: 1}\n", "ok.yaml");
  EXPECT_TRUE(Config::parse(ok.to_yaml(), "again.yaml").root().same_value(ok.root()));
}

TEST(YamlDocumentsTest, LoadRefusesAFileWithSeveralDocuments) {
  const fs::path dir = fs::temp_directory_path() / ("efflow_multi_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "base.yaml") << "train: {steps: 1}\n---\ntrain: {steps: 2}\n";
  std::ofstream(dir / "exp.yaml") << "defaults: [base]\n";
  const std::string message =
      user_error([&] { Config::load((dir / "exp.yaml").string(), {}, {}); });
  EXPECT_NE(message.find("base.yaml:2: a second YAML document starts here"), std::string::npos)
      << message;
  fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------------

TEST(PathComponentTest, NamesThatLeaveTheirFolderAreRefused) {
  for (const std::string& bad :
       std::vector<std::string>{"../../x", "/abs/path", "a/b", "..", ".", "", "a\\b", "tab\tname",
                                std::string(256, 'n')}) {
    EXPECT_NE(path_component_problem(bad), "") << "'" << bad << "'";
  }
  EXPECT_EQ(path_component_problem(std::string("../../x")),
            "expected a plain name for a folder (no '/', '\\' or '..', at most 255 bytes), got "
            "'../../x'");
  for (const std::string& good :
       std::vector<std::string>{"toy_cfm", "run-1.2", "a..b", "...", std::string(255, 'n')}) {
    EXPECT_EQ(path_component_problem(good), "") << "'" << good << "'";
  }
  // One line, whatever the name holds.
  EXPECT_EQ(path_component_problem(std::string("two\nlines")),
            "expected a plain name for a folder (no '/', '\\' or '..', at most 255 bytes), got "
            "'two\\x0alines'");
  EXPECT_EQ(path_component_problem(int64_t{3}), "");  // a wrong type is the type check's to name
}

TEST(PathComponentTest, AFieldCheckRunsAtValidationNamingTheKey) {
  ConfigSchema top;
  top.field({"name", ParamType::kString, std::string("run"), "run name"}, path_component_problem);
  top.validate(Config::parse("name: toy_cfm\n", "exp.yaml").root(), nullptr);
  top.validate(Config::parse("{}\n", "exp.yaml").root(), nullptr);  // the default is fine
  EXPECT_EQ(user_error([&] {
              top.validate(Config::parse("# the run\nname: ../../x\n", "exp.yaml").root(), nullptr);
            }),
            "exp.yaml:2: name: expected a plain name for a folder (no '/', '\\' or '..', at "
            "most 255 bytes), got '../../x'");
  EXPECT_EQ(user_error([&] { top.params(Config::parse("name: /tmp/x\n", "e.yaml").root()); }),
            "e.yaml:1: name: expected a plain name for a folder (no '/', '\\' or '..', at most "
            "255 bytes), got '/tmp/x'");
  // Merged into another schema (as experiment sections are), the check goes along.
  ConfigSchema merged;
  merged.merge(top);
  Config c = Config::parse("name: a\n", "exp.yaml");
  c.apply_override("name=../up");
  EXPECT_EQ(user_error([&] { merged.validate(c.root(), nullptr); }),
            "command line override 'name=../up': name: expected a plain name for a folder (no "
            "'/', '\\' or '..', at most 255 bytes), got '../up'");
}

TEST(BlockContextTest, RunningOutOfMemoryWhileBuildingABlockIsReportedAtTheBlock) {
  Config c = Config::parse("a: 1\npolicy:\n  field: {type: mlp}\n", "exp.yaml");
  const std::string message = user_error(
      [&] { with_block_context(c.at("policy"), []() -> int { throw std::bad_alloc(); }); });
  EXPECT_EQ(message,
            "exp.yaml:3: policy: out of memory while building it: a size in it (widths, counts, "
            "batch size) is too large for this machine");
}

}  // namespace
}  // namespace efflow
