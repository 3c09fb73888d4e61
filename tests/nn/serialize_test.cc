#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "efflow/data/checkpoint_file.h"
#include "efflow/nn/adamw.h"
#include "efflow/nn/ema.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/sequential.h"

namespace efflow::nn {
namespace {

namespace fs = std::filesystem;

class SerializeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("efflow_nn_serialize_" +
            std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

std::shared_ptr<Sequential> make_net(Rng& rng, int64_t hidden = 4) {
  auto net = std::make_shared<Sequential>();
  net->push_back(std::make_shared<Linear>(3, hidden, rng));
  net->push_back(std::make_shared<Linear>(hidden, 2, rng));
  return net;
}

TEST_F(SerializeTest, ModuleRoundTripsAndLeavesNoTemporaryFile) {
  Rng rng(1);
  auto a = make_net(rng), b = make_net(rng);
  ASSERT_NE(a->find_tensor("0.weight").to_vector(), b->find_tensor("0.weight").to_vector());
  save_module(*a, path("net.h5"));
  load_module(*b, path("net.h5"));
  for (auto& [name, t] : a->state_dict())
    EXPECT_EQ(t.to_vector(), b->find_tensor(name).to_vector()) << name;
  int files = 0;
  for (auto& entry : fs::directory_iterator(dir_)) {
    ++files;
    EXPECT_EQ(entry.path().filename(), "net.h5");
  }
  EXPECT_EQ(files, 1);
  // Datasets are named by the dotted parameter names under /params.
  Archive archive = load_archive(path("net.h5"));
  EXPECT_TRUE(archive.contains("/params/1.bias"));
  EXPECT_EQ(archive.names_in("params").size(), 4u);
  EXPECT_EQ(archive.string_attribute("module"), "Sequential");
}

TEST_F(SerializeTest, SavingOverwritesAtomically) {
  Rng rng(2);
  auto a = make_net(rng);
  save_module(*a, path("net.h5"));
  a->find_tensor("0.bias").fill_(7.0);
  save_module(*a, path("net.h5"));
  auto b = make_net(rng);
  load_module(*b, path("net.h5"));
  EXPECT_EQ(b->find_tensor("0.bias").to_vector()[0], 7.0);
}

TEST_F(SerializeTest, MisShapedParameterNamesItAndBothShapes) {
  Rng rng(3);
  save_module(*make_net(rng, 4), path("net.h5"));
  auto other = make_net(rng, 5);
  const std::vector<double> before = other->find_tensor("0.weight").to_vector();
  try {
    load_module(*other, path("net.h5"));
    FAIL() << "expected UserError";
  } catch (const UserError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("net.h5"), std::string::npos) << msg;
    EXPECT_NE(msg.find("'0.weight' has shape [4, 3] in the file but [5, 3]"), std::string::npos)
        << msg;
  }
  EXPECT_EQ(other->find_tensor("0.weight").to_vector(), before);  // nothing was changed
}

TEST_F(SerializeTest, MissingAndExtraParametersAreRefused) {
  Rng rng(4);
  auto small = std::make_shared<Sequential>();
  small->push_back(std::make_shared<Linear>(3, 4, rng));
  save_module(*small, path("small.h5"));
  try {
    load_module(*make_net(rng), path("small.h5"));
    FAIL() << "expected UserError";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("'1.weight' [2, 4] of Sequential is missing"),
              std::string::npos)
        << e.what();
  }
  save_module(*make_net(rng), path("big.h5"));
  auto only_first = std::make_shared<Sequential>();
  only_first->push_back(std::make_shared<Linear>(3, 4, rng));
  try {
    load_module(*only_first, path("big.h5"));
    FAIL() << "expected UserError";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("'/params/1.weight' [2, 4] is not a parameter"),
              std::string::npos)
        << e.what();
  }
}

TEST_F(SerializeTest, BadFilesAreUserErrors) {
  Rng rng(5);
  auto net = make_net(rng);
  EXPECT_THROW(load_module(*net, path("absent.h5")), UserError);
  { std::ofstream(path("text.h5")) << "not hdf5"; }
  EXPECT_THROW(load_module(*net, path("text.h5")), UserError);
  EXPECT_THROW(save_module(*net, path("no/such/folder/net.h5")), UserError);
}

TEST_F(SerializeTest, AFlippedBitInTheWeightsIsRefusedByItsChecksum) {
  // A tensor of one distinctive value, so that its bytes can be found in the file.
  const float marker = 1234.5678f;
  Archive archive;
  archive.put("params/w", Tensor::full({64}, marker));
  archive.put("params/b", Tensor::full({3}, 0.5f));
  save_archive(archive, path("ok.h5"));
  EXPECT_EQ(load_archive(path("ok.h5")).get("params/w").to_vector()[7], marker);
  // The checksum is not an attribute of the archive's.
  EXPECT_FALSE(load_archive(path("ok.h5")).has_attribute("params/w/efflow_fnv1a64"));

  std::ifstream in(path("ok.h5"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string pattern(sizeof marker, '\0');
  std::memcpy(pattern.data(), &marker, sizeof marker);
  const size_t at = bytes.find(pattern + pattern);
  ASSERT_NE(at, std::string::npos);
  bytes[at + 2 * sizeof marker] ^= 0x01;  // the lowest mantissa bit of one value
  std::ofstream(path("flipped.h5"), std::ios::binary) << bytes;
  try {
    load_archive(path("flipped.h5"));
    ADD_FAILURE() << "a flipped bit loaded";
  } catch (const UserError& e) {
    EXPECT_EQ(std::string(e.what()), path("flipped.h5") +
                                         ": dataset '/params/w' does not match its checksum: the "
                                         "file is damaged (a changed byte)");
  }
}

TEST_F(SerializeTest, OptimizerStateAndAttributesRoundTrip) {
  Rng rng(6);
  auto net = make_net(rng);
  AdamW adamw(net->named_parameters(), AdamWOptions{.lr = 3e-4});
  for (auto& p : net->parameters()) p.set_grad(Tensor::ones(p.shape()));
  adamw.step();
  adamw.step();
  Archive out;
  write_module(out, "model", *net);
  write_optimizer(out, "optimizer", adamw);
  out.set_attribute("train/step", int64_t{2});
  out.set_attribute("train/note", std::string("hello"));
  save_archive(out, path("ckpt.h5"));

  Archive in = load_archive(path("ckpt.h5"));
  EXPECT_EQ(in.int_attribute("train/step"), 2);
  EXPECT_EQ(in.string_attribute("train/note"), "hello");
  EXPECT_THROW(in.int_attribute("train/note"), UserError);
  EXPECT_DOUBLE_EQ(in.double_attribute("optimizer/lr"), 3e-4);
  auto net2 = make_net(rng);
  AdamW adamw2(net2->named_parameters(), AdamWOptions{.lr = 1.0});
  read_module(in, "model", *net2);
  read_optimizer(in, "optimizer", adamw2);
  EXPECT_DOUBLE_EQ(adamw2.lr(), 3e-4);
  ASSERT_EQ(adamw2.state().size(), adamw.state().size());
  for (size_t i = 0; i < adamw.state().size(); ++i) {
    EXPECT_EQ(adamw2.state()[i].step, 2);
    EXPECT_EQ(adamw2.state()[i].exp_avg.to_vector(), adamw.state()[i].exp_avg.to_vector());
    EXPECT_EQ(adamw2.state()[i].exp_avg_sq.to_vector(), adamw.state()[i].exp_avg_sq.to_vector());
  }
  // Both continue identically.
  for (auto* n : {net.get(), net2.get()})
    for (auto& p : n->parameters()) p.set_grad(Tensor::full(p.shape(), 0.5));
  adamw.step();
  adamw2.step();
  EXPECT_EQ(net->find_tensor("1.weight").to_vector(), net2->find_tensor("1.weight").to_vector());
}

TEST_F(SerializeTest, EmaRoundTripsWithItsStepCount) {
  Rng rng(7);
  auto model = make_net(rng);
  EmaModel ema(make_net(rng), *model);
  for (int i = 0; i < 4; ++i) ema.update(*model);
  Archive out;
  write_ema(out, "ema", ema);
  save_archive(out, path("ema.h5"));
  EmaModel restored(make_net(rng), *make_net(rng));
  read_ema(load_archive(path("ema.h5")), "ema", restored);
  EXPECT_EQ(restored.optimization_step(), 4);
  EXPECT_EQ(restored.averaged().find_tensor("1.weight").to_vector(),
            ema.averaged().find_tensor("1.weight").to_vector());
}

}  // namespace
}  // namespace efflow::nn
