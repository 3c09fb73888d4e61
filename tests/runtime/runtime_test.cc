// The runtime against its fixture (make_fixture.sh: a tiny lift policy trained, exported and
// recorded by the real commands): the bundle reads back to the same bytes; the C API acts
// bit for bit as `efflow eval`'s decision path does for the same bundle, observations and
// seed; damaged, truncated, newer or inconsistent files and every misuse of the C API are one
// status and one message.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "efflow/registry/schema.h"
#include "efflow/runtime/bundle.h"
#include "efflow/runtime/c_api.h"
#include "efflow/sim/task.h"
#include "efflow/train/evaluate.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;
const fs::path kFixture = EFFLOW_RUNTIME_FIXTURE;

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string parse_error(const std::string& bytes) {
  try {
    parse_policy_bundle(
        std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()),
        "b.efpb");
  } catch (const UserError& e) {
    return e.what();
  }
  return "";
}

// The file with its header replaced by `edit(header)` and the checksum made right again, so
// that the reader's checks of the content (not the checksum) are what refuse it.
std::string with_header(const std::string& bytes,
                        const std::function<void(nlohmann::ordered_json&)>& edit) {
  uint64_t n = 0;
  std::memcpy(&n, bytes.data() + 16, 8);
  auto header = nlohmann::ordered_json::parse(bytes.substr(24, n));
  edit(header);
  const std::string text = header.dump(1);
  std::string out = bytes.substr(0, 16);
  const uint64_t size = text.size();
  out.append(reinterpret_cast<const char*>(&size), 8);
  out += text;
  out += bytes.substr(24 + n, bytes.size() - 8 - 24 - n);
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : out) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  out.append(reinterpret_cast<const char*>(&h), 8);
  return out;
}

TEST(PolicyBundle, ReadsBackToTheSameBytes) {
  const std::string bytes = slurp(kFixture / "policy.efpb");
  ASSERT_GT(bytes.size(), 1000u);
  const PolicyBundle b = read_policy_bundle((kFixture / "policy.efpb").string());
  EXPECT_EQ(serialize_policy_bundle(b), bytes);
  EXPECT_EQ(b.shapes.action_dim, 10);
  EXPECT_EQ(b.prediction.target, PredictionTarget::kCleanAction);
  EXPECT_EQ(b.objective.at("type").as_string(), "fabo");
  EXPECT_EQ(b.decision.selection.candidates, 5);
  EXPECT_EQ(b.decision.features.size(), 5u);
}

TEST(PolicyBundle, DamagedTruncatedNewerAndInconsistentFilesAreOneMessage) {
  const std::string bytes = slurp(kFixture / "policy.efpb");
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x40;
  EXPECT_NE(parse_error(flipped).find("b.efpb: checksum mismatch"), std::string::npos);
  EXPECT_NE(parse_error(bytes.substr(0, bytes.size() - 100)).find("b.efpb: "), std::string::npos);
  EXPECT_NE(parse_error(bytes.substr(0, 5)).find("truncated"), std::string::npos);
  EXPECT_NE(parse_error("").find("truncated"), std::string::npos);
  std::string magic = bytes;
  magic[0] = 'X';
  EXPECT_NE(parse_error(magic).find("not an efflow policy bundle"), std::string::npos);
  std::string newer = bytes;
  newer[8] = 2;
  EXPECT_NE(parse_error(newer).find("format version 2; this efflow reads versions 1..1"),
            std::string::npos);
  // Content errors name the header field.
  EXPECT_NE(parse_error(with_header(bytes, [](auto& h) { h["decision"]["candidates"] = 0; }))
                .find("header decision.candidates: expected 1..1024, got 0"),
            std::string::npos);
  EXPECT_NE(parse_error(with_header(bytes, [](auto& h) { h["tensors"][0]["offset"] = 1 << 30; }))
                .find("header tensors[0].offset"),
            std::string::npos);
  EXPECT_NE(
      parse_error(
          with_header(bytes, [](auto& h) { h["decision"]["observations"][0]["raw_shape"] = {7}; }))
          .find("header decision.observations[0]"),
      std::string::npos);
  EXPECT_NE(parse_error(with_header(bytes, [](auto& h) { h.erase("shapes"); }))
                .find("header shapes: missing"),
            std::string::npos);
  // A plugin this efflow does not have: refused when the policy is built, naming it.
  const std::string unknown =
      with_header(bytes, [](auto& h) { h["components"]["objective"]["type"] = "nosuch"; });
  const PolicyBundle b = parse_policy_bundle(
      std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(unknown.data()), unknown.size()),
      "b.efpb");
  try {
    load_policy_bundle(b, Registry::global());
    ADD_FAILURE() << "an unknown objective was loaded";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("nosuch"), std::string::npos) << e.what();
  }
}

// The C API from the file against the decision path of `efflow eval` (export_sim_run's bundle,
// in memory): the same actions, bit for bit, along 40 steps of lift D0 and a second episode.
TEST(CApi, ActsBitForBitAsEvalsDecisionPath) {
  fs::current_path(kFixture);  // the run's data.path is relative to where it was trained
  const LoadedPolicy eval_policy = load_policy_bundle(
      export_sim_run((kFixture / "run").string(), Registry::global(), "final"), Registry::global());
  DecisionRuntime reference(*eval_policy.policy, eval_policy.decision);
  efflow_policy* policy = nullptr;
  char error[512];
  ASSERT_EQ(efflow_policy_open((kFixture / "policy.efpb").c_str(), &policy, error, sizeof error),
            EFFLOW_OK)
      << error;
  ConfigNode block = ConfigNode::map();
  block.set("type", ConfigNode::from_string("lift"));
  const std::shared_ptr<Task> task = create_plugin<Task>(Registry::global(), block);
  int decisions = 0;
  for (uint64_t episode : {0ull, 1ull}) {
    task->reset(kEvalSeedBase + episode, "D0");
    reference.reset(episode ^ 0x9e3779b97f4a7c15ull);
    ASSERT_EQ(efflow_policy_reset(policy, episode ^ 0x9e3779b97f4a7c15ull), EFFLOW_OK);
    for (int step = 0; step < 40; ++step) {
      const ObservationDict observation = task->observe(false);
      decisions += reference.decides_next() ? 1 : 0;
      const std::span<const double> expected = reference.act(observation);
      for (const ObservationFeature& f : reference.features()) {
        const std::vector<float>& v = observation.at(f.key).f32;
        ASSERT_EQ(efflow_policy_set_input_f32(policy, f.key.c_str(), v.data(), v.size()), EFFLOW_OK)
            << efflow_policy_error(policy);
      }
      double action[7];
      ASSERT_EQ(efflow_policy_act(policy, action, 7), EFFLOW_OK) << efflow_policy_error(policy);
      for (int d = 0; d < 7; ++d) {
        ASSERT_EQ(std::memcmp(&action[d], &expected[d], sizeof(double)), 0)
            << "episode " << episode << " step " << step << " value " << d;
      }
      task->step(expected);
    }
  }
  EXPECT_EQ(decisions, 10);  // 40 steps of 8-step chunks, twice
  efflow_policy_close(policy);
}

TEST(CApi, MisuseIsAStatusAndOneMessage) {
  char error[512];
  efflow_policy* policy = reinterpret_cast<efflow_policy*>(1);
  EXPECT_EQ(efflow_policy_open("/nonexistent/p.efpb", &policy, error, sizeof error),
            EFFLOW_ERROR_BUNDLE);
  EXPECT_EQ(policy, nullptr);
  EXPECT_NE(std::string(error).find("/nonexistent/p.efpb"), std::string::npos) << error;
  EXPECT_EQ(efflow_policy_open(nullptr, &policy, error, sizeof error), EFFLOW_ERROR_ARGUMENT);
  EXPECT_EQ(efflow_policy_open("x", nullptr, error, 4), EFFLOW_ERROR_ARGUMENT);
  EXPECT_EQ(std::strlen(error), 3u);  // truncated to the buffer
  double action[7];
  EXPECT_EQ(efflow_policy_act(nullptr, action, 7), EFFLOW_ERROR_ARGUMENT);
  EXPECT_EQ(efflow_policy_reset(nullptr, 0), EFFLOW_ERROR_ARGUMENT);
  EXPECT_STRNE(efflow_policy_error(nullptr), "");
  efflow_policy_close(nullptr);

  ASSERT_EQ(efflow_policy_open((kFixture / "policy.efpb").c_str(), &policy, error, sizeof error),
            EFFLOW_OK);
  size_t inputs = 0;
  ASSERT_EQ(efflow_policy_input_count(policy, &inputs), EFFLOW_OK);
  ASSERT_EQ(inputs, 5u);
  const char* name = nullptr;
  size_t count = 0;
  ASSERT_EQ(efflow_policy_input(policy, 0, &name, nullptr, nullptr, nullptr, &count), EFFLOW_OK);
  EXPECT_EQ(efflow_policy_input(policy, 5, &name, nullptr, nullptr, nullptr, &count),
            EFFLOW_ERROR_ARGUMENT);
  EXPECT_EQ(efflow_policy_act(policy, action, 7), EFFLOW_ERROR_STATE);
  EXPECT_NE(std::string(efflow_policy_error(policy)).find("act before reset"), std::string::npos);
  ASSERT_EQ(efflow_policy_reset(policy, 1), EFFLOW_OK);
  EXPECT_EQ(efflow_policy_act(policy, action, 7), EFFLOW_ERROR_STATE);
  EXPECT_NE(std::string(efflow_policy_error(policy)).find("was not given since reset"),
            std::string::npos);
  std::vector<float> values(count + 1, 0.5f);
  EXPECT_EQ(efflow_policy_set_input_f32(policy, name, values.data(), count + 1),
            EFFLOW_ERROR_ARGUMENT);
  EXPECT_NE(std::string(efflow_policy_error(policy)).find(std::string(name) + "' takes"),
            std::string::npos);
  EXPECT_EQ(efflow_policy_set_input_f32(policy, "nosuch", values.data(), count),
            EFFLOW_ERROR_ARGUMENT);
  values[0] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(efflow_policy_set_input_f32(policy, name, values.data(), count), EFFLOW_ERROR_ARGUMENT);
  EXPECT_NE(std::string(efflow_policy_error(policy)).find("not finite"), std::string::npos);
  EXPECT_EQ(efflow_policy_set_input_u8(policy, name, reinterpret_cast<const uint8_t*>("abc"), 3),
            EFFLOW_ERROR_ARGUMENT);
  EXPECT_EQ(efflow_policy_set_nfe(policy, 0), EFFLOW_ERROR_ARGUMENT);
  EXPECT_EQ(efflow_policy_act(policy, action, 3), EFFLOW_ERROR_ARGUMENT);
  efflow_policy_close(policy);
}

}  // namespace
}  // namespace efflow
