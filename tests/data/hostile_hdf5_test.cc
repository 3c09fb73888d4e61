// Hostile and damaged HDF5 files, made here with the HDF5 C++ API: links that lead nowhere, a
// group where a dataset belongs and the other way round, NaN and inf values, and checkpoints
// with a missing, damaged or absurdly large dataset. Each must be a one-line UserError that
// names the file and the HDF5 object, never an HDF5 exception escaping (the CLI would abort)
// nor a value read as if nothing were wrong. Also: RobomimicWriter leaves an existing file
// alone until finish().
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include "efflow/data/checkpoint_file.h"
#include "efflow/data/robomimic.h"
#include "efflow/data/sequence_dataset.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/sequential.h"

namespace efflow::data {
namespace {

namespace fs = std::filesystem;

void write_rows(H5::Group& g, const std::string& name, hsize_t rows, hsize_t cols, double value) {
  const hsize_t dims[2] = {rows, cols};
  H5::DataSet ds = g.createDataSet(name, H5::PredType::IEEE_F64LE, H5::DataSpace(2, dims));
  const std::vector<double> values(rows * cols, value);
  ds.write(values.data(), H5::PredType::NATIVE_DOUBLE);
}

// The message of the UserError `body` throws; a failure when it throws none or another type.
template <class F>
std::string user_error(F&& body) {
  try {
    body();
  } catch (const UserError& e) {
    return e.what();
  } catch (const H5::Exception& e) {
    ADD_FAILURE() << "an HDF5 exception escaped: " << e.getDetailMsg();
    return "";
  }
  ADD_FAILURE() << "no UserError";
  return "";
}

class HostileHdf5Test : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = fs::temp_directory_path() / ("efflow_hostile_" + test + "_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    path_ = (dir_ / "demos.hdf5").string();
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A small valid dataset: demo_0 and demo_1, 4 steps of 7-D actions, 33-D states and a 3-D
  // obs/cube_pos each, masks train = both. Tests then damage it through `file`.
  void write_valid(const std::function<void(H5::H5File& file)>& damage = {}) {
    H5::H5File file(path_, H5F_ACC_TRUNC);
    H5::Group data = file.createGroup("data");
    H5::StrType text(H5::PredType::C_S1, H5T_VARIABLE);
    data.createAttribute("env_args", text, H5::DataSpace(H5S_SCALAR))
        .write(text, std::string(R"({"env_name": "lift"})"));
    for (const char* demo : {"demo_0", "demo_1"}) {
      H5::Group g = data.createGroup(demo);
      write_rows(g, "actions", 4, 7, 0.5);
      write_rows(g, "states", 4, 33, 0.0);
      H5::Group obs = g.createGroup("obs");
      write_rows(obs, "cube_pos", 4, 3, 0.25);
    }
    H5::Group mask = file.createGroup("mask");
    H5::StrType name(H5::PredType::C_S1, 6);
    const hsize_t two[1] = {2};
    mask.createDataSet("train", name, H5::DataSpace(1, two)).write("demo_0demo_1", name);
    if (damage) damage(file);
  }

  // Sets element (row, col) of data/<demo>/<key> to `value`.
  void set_value(const std::string& demo, const std::string& key, hsize_t row, hsize_t col,
                 double value) {
    H5::H5File file(path_, H5F_ACC_RDWR);
    H5::DataSet ds = file.openDataSet("data/" + demo + "/" + key);
    const H5::DataSpace space = ds.getSpace();
    hsize_t dims[2];
    space.getSimpleExtentDims(dims);
    std::vector<double> values(dims[0] * dims[1]);
    ds.read(values.data(), H5::PredType::NATIVE_DOUBLE);
    values[row * dims[1] + col] = value;
    ds.write(values.data(), H5::PredType::NATIVE_DOUBLE);
  }

  std::string p() const { return "'" + path_ + "': "; }

  fs::path dir_;
  std::string path_;
};

TEST_F(HostileHdf5Test, TheValidFileReads) {
  write_valid();
  const RobomimicReader reader(path_);
  EXPECT_EQ(reader.demo_names(), (std::vector<std::string>{"demo_0", "demo_1"}));
  EXPECT_EQ(reader.read("demo_1", "actions").values.size(), 28u);
  SequenceOptions o;
  o.horizon = 2;
  EXPECT_GT(SequenceDataset(reader, {"actions", "obs/cube_pos"}, o).size(), 0);
}

TEST_F(HostileHdf5Test, ADanglingSoftLinkInDataIsNamedWhenTheFileIsOpened) {
  // Listing the demos touches every demo_<i> link, so even a replay of demo_0 alone stops.
  write_valid([](H5::H5File& file) { file.link(H5L_TYPE_SOFT, "/nowhere", "/data/demo_2"); });
  EXPECT_EQ(user_error([&] { RobomimicReader r(path_); }),
            p() + "data/demo_2 is a soft link to '/nowhere', which does not exist");
}

TEST_F(HostileHdf5Test, AnExternalLinkToAMissingFileIsNamed) {
  const std::string missing = (dir_ / "missing.hdf5").string();
  write_valid([&](H5::H5File& file) {
    H5Lcreate_external(missing.c_str(), "/data/demo_0", file.getId(), "data/demo_7", H5P_DEFAULT,
                       H5P_DEFAULT);
  });
  EXPECT_EQ(user_error([&] { RobomimicReader r(path_); }),
            p() + "data/demo_7 is an external link to '/data/demo_0' in file '" + missing +
                "', which cannot be opened (a missing file or object)");
}

TEST_F(HostileHdf5Test, BrokenLinksInsideADemoAreNamed) {
  write_valid([](H5::H5File& file) {
    file.unlink("data/demo_0/actions");
    file.link(H5L_TYPE_SOFT, "/data/demo_0/removed", "/data/demo_0/actions");
    H5Lcreate_external("/nonexistent/elsewhere.hdf5", "/obs", file.getId(), "data/demo_1/next_obs",
                       H5P_DEFAULT, H5P_DEFAULT);
  });
  const RobomimicReader reader(path_);
  EXPECT_EQ(user_error([&] { reader.read("demo_0", "actions"); }),
            p() + "data/demo_0/actions is a soft link to '/data/demo_0/removed', which does not " +
                "exist");
  EXPECT_EQ(user_error([&] { reader.has("demo_0", "actions"); }),
            p() + "data/demo_0/actions is a soft link to '/data/demo_0/removed', which does not " +
                "exist");
  EXPECT_EQ(user_error([&] { reader.read("demo_1", "next_obs/cube_pos"); }),
            p() +
                "data/demo_1/next_obs is an external link to '/obs' in file "
                "'/nonexistent/elsewhere.hdf5', which cannot be opened (a missing file or "
                "object)");
  // Listed as broken where the reader says what a group holds.
  EXPECT_EQ(user_error([&] { reader.read("demo_0", "rewards"); }),
            p() + "data/demo_0 has no dataset 'rewards' (it has: actions (broken link), obs/, " +
                "states)");
}

TEST_F(HostileHdf5Test, AGroupWhereADatasetBelongsIsNamed) {
  write_valid([](H5::H5File& file) {
    file.unlink("data/demo_0/actions");
    file.createGroup("data/demo_0/actions");
  });
  const RobomimicReader reader(path_);
  EXPECT_EQ(user_error([&] { reader.read("demo_0", "actions"); }),
            p() + "data/demo_0/actions is a group, expected a dataset");
  EXPECT_FALSE(reader.has("demo_0", "actions"));  // asking is no error
  EXPECT_EQ(user_error([&] { reader.num_samples("demo_0"); }),
            p() + "data/demo_0/actions is a group, expected a dataset");
  SequenceOptions o;
  o.horizon = 2;
  EXPECT_EQ(user_error([&] { SequenceDataset(reader, {"actions"}, o); }),
            p() + "data/demo_0/actions is a group, expected a dataset");
}

// Actions of shape (T, 7, 1) hold the right numbers in the wrong layout: refused, not read as
// rows of 7 (nor states of any rank but 2).
TEST_F(HostileHdf5Test, ActionsOrStatesOfAnotherRankAreRefused) {
  write_valid([](H5::H5File& file) {
    file.unlink("data/demo_0/actions");
    const hsize_t dims[3] = {4, 7, 1};
    H5::Group g = file.openGroup("data/demo_0");
    const std::vector<double> values(28, 0.5);
    g.createDataSet("actions", H5::PredType::IEEE_F64LE, H5::DataSpace(3, dims))
        .write(values.data(), H5::PredType::NATIVE_DOUBLE);
    file.unlink("data/demo_1/states");
    const hsize_t flat[1] = {4 * 33};
    const std::vector<double> zeros(4 * 33, 0.0);
    file.openGroup("data/demo_1")
        .createDataSet("states", H5::PredType::IEEE_F64LE, H5::DataSpace(1, flat))
        .write(zeros.data(), H5::PredType::NATIVE_DOUBLE);
  });
  const RobomimicReader reader(path_);
  EXPECT_EQ(user_error([&] { reader.read("demo_0", "actions"); }),
            p() +
                "dataset 'data/demo_0/actions' has 3 dimensions, expected 2 (steps, values per "
                "step)");
  EXPECT_EQ(user_error([&] { reader.read("demo_1", "states"); }),
            p() +
                "dataset 'data/demo_1/states' has 1 dimensions, expected 2 (steps, values per "
                "step)");
}

// A header may claim a shape no memory holds: a chunked dataset that was never written costs
// nothing on disk (found by fuzz_robomimic as a damaged header; std::length_error before).
TEST_F(HostileHdf5Test, AShapeLargerThanMemoryIsRefusedBeforeAllocating) {
  write_valid([](H5::H5File& file) {
    file.unlink("data/demo_0/actions");
    const hsize_t dims[2] = {hsize_t{1} << 40, 7}, chunk[2] = {1024, 7};
    H5::DSetCreatPropList chunked;
    chunked.setChunk(2, chunk);
    file.openGroup("data/demo_0")
        .createDataSet("actions", H5::PredType::IEEE_F64LE, H5::DataSpace(2, dims), chunked);
  });
  const RobomimicReader reader(path_);
  const std::string error = user_error([&] { reader.read("demo_0", "actions"); });
  EXPECT_EQ(error.rfind(p() + "dataset 'data/demo_0/actions' claims shape [1099511627776, 7], "
                              "more than this machine's ",
                        0),
            0u)
      << error;
  EXPECT_NE(error.find("MiB of memory (a damaged file?)"), std::string::npos) << error;
}

TEST_F(HostileHdf5Test, ADatasetWhereAGroupBelongsIsNamed) {
  {
    H5::H5File file(path_, H5F_ACC_TRUNC);
    H5::Group root = file.openGroup("/");
    write_rows(root, "data", 3, 1, 0.0);
  }
  EXPECT_EQ(user_error([&] { RobomimicReader r(path_); }),
            p() + "data is a dataset, expected a group");
  write_valid([](H5::H5File& file) {
    H5::Group data = file.openGroup("data");
    write_rows(data, "demo_2", 4, 3, 0.0);
  });
  EXPECT_EQ(user_error([&] { RobomimicReader r(path_); }),
            p() + "data/demo_2 is a dataset, expected a group");
}

TEST_F(HostileHdf5Test, AnObsDatasetWhereItsGroupBelongsIsNamed) {
  write_valid([](H5::H5File& file) {
    file.unlink("data/demo_1/obs");
    H5::Group demo = file.openGroup("data/demo_1");
    write_rows(demo, "obs", 4, 3, 0.0);
  });
  const RobomimicReader reader(path_);
  EXPECT_EQ(user_error([&] { reader.read("demo_1", "obs/cube_pos"); }),
            p() + "data/demo_1/obs is a dataset, expected a group");
  EXPECT_EQ(user_error([&] { reader.obs_keys("demo_1"); }),
            p() + "data/demo_1/obs is a dataset, expected a group");
}

TEST_F(HostileHdf5Test, NonFiniteValuesNameTheDemoAndStep) {
  write_valid();
  set_value("demo_1", "actions", 2, 5, std::nan(""));
  set_value("demo_0", "obs/cube_pos", 3, 0, -std::numeric_limits<double>::infinity());
  const RobomimicReader reader(path_);
  EXPECT_EQ(user_error([&] { reader.read("demo_1", "actions"); }),
            p() + "dataset 'data/demo_1/actions' holds a non-finite value (nan) at step 2 (value " +
                "5 of the row)");
  EXPECT_EQ(user_error([&] { reader.read("demo_0", "obs/cube_pos"); }),
            p() + "dataset 'data/demo_0/obs/cube_pos' holds a non-finite value (-inf) at step 3 " +
                "(value 0 of the row)");
  // Training reads through the same reader: it refuses the file before any step.
  SequenceOptions o;
  o.horizon = 2;
  EXPECT_EQ(user_error([&] { SequenceDataset(reader, {"actions"}, o); }),
            p() + "dataset 'data/demo_1/actions' holds a non-finite value (nan) at step 2 (value " +
                "5 of the row)");
}

TEST_F(HostileHdf5Test, ValuesBeyondFloat32AreRefusedForTraining) {
  write_valid();
  set_value("demo_0", "actions", 1, 0, 1e300);
  const RobomimicReader reader(path_);
  EXPECT_EQ(reader.read("demo_0", "actions").values[7], 1e300);  // finite, read as stored
  SequenceOptions o;
  o.horizon = 2;
  EXPECT_EQ(user_error([&] { SequenceDataset(reader, {"actions"}, o); }),
            p() + "data/demo_0/actions holds 1e+300 at step 1, beyond float32's range");
}

TEST_F(HostileHdf5Test, ANumSamplesThatIsNoCountIsNamed) {
  write_valid([](H5::H5File& file) {
    H5::Group g = file.openGroup("data/demo_0");
    const double nan = std::nan("");
    g.createAttribute("num_samples", H5::PredType::IEEE_F64LE, H5::DataSpace(H5S_SCALAR))
        .write(H5::PredType::NATIVE_DOUBLE, &nan);
    H5::Group h = file.openGroup("data/demo_1");
    const int64_t minus = -3;
    h.createAttribute("num_samples", H5::PredType::STD_I64LE, H5::DataSpace(H5S_SCALAR))
        .write(H5::PredType::NATIVE_INT64, &minus);
  });
  const RobomimicReader reader(path_);
  EXPECT_EQ(user_error([&] { reader.num_samples("demo_0"); }),
            p() + "attribute 'data/demo_0.num_samples' is nan, not a whole number");
  EXPECT_EQ(user_error([&] { reader.num_samples("demo_1"); }),
            p() + "attribute 'data/demo_1.num_samples' is -3, not a count");
}

// A mask listing a demo three times would weigh it three times: refused, naming the demo.
TEST_F(HostileHdf5Test, AMaskThatRepeatsADemoIsRefused) {
  write_valid([](H5::H5File& file) {
    H5::StrType name(H5::PredType::C_S1, 6);
    const hsize_t four[1] = {4};
    file.openGroup("mask")
        .createDataSet("thrice", name, H5::DataSpace(1, four))
        .write("demo_0demo_1demo_0demo_0", name);
  });
  const RobomimicReader reader(path_);
  EXPECT_EQ(reader.mask("train"), (std::vector<std::string>{"demo_0", "demo_1"}));
  EXPECT_EQ(user_error([&] { reader.mask("thrice"); }),
            p() + "dataset 'mask/thrice' lists 'demo_0' 3 times (each demo at most once)");
}

// --- RobomimicWriter: an existing file stays as it was until finish() ----------------------

std::string slurp(const fs::path& path) {
  std::stringstream text;
  text << std::ifstream(path, std::ios::binary).rdbuf();
  return text.str();
}

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir))
    names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

Demo tiny_demo() {
  Demo d;
  d.actions = {{1, 2}, {3, 4}};
  d.states = {{0}, {1}};
  d.rewards = {0, 1};
  d.dones = {0, 1};
  d.obs = d.next_obs = std::vector<ObservationDict>(2);
  return d;
}

TEST_F(HostileHdf5Test, AWriterThatDoesNotFinishLeavesTheOldFile) {
  { std::ofstream(path_, std::ios::binary) << "the old file"; }
  {
    RobomimicWriter writer(path_, "{}");
    writer.add_demo(tiny_demo());
    // The demos are in memory until finish(): nothing else is on disk.
    EXPECT_EQ(files_in(dir_), std::vector<std::string>{"demos.hdf5"});
    EXPECT_EQ(slurp(path_), "the old file");
  }  // destroyed unfinished: an error or Ctrl-C in the caller
  EXPECT_EQ(slurp(path_), "the old file");
  EXPECT_EQ(files_in(dir_), std::vector<std::string>{"demos.hdf5"});
  {
    RobomimicWriter writer(path_, "{}");
    writer.add_demo(tiny_demo());
    writer.finish();
  }
  EXPECT_EQ(files_in(dir_), std::vector<std::string>{"demos.hdf5"});
  EXPECT_EQ(RobomimicReader(path_).demo_names(), std::vector<std::string>{"demo_0"});
  EXPECT_EQ(user_error([&] { RobomimicWriter w((dir_ / "no/such/out.hdf5").string(), "{}"); }),
            "cannot create dataset file '" + (dir_ / "no/such/out.hdf5").string() + "': folder '" +
                (dir_ / "no/such").string() + "' does not exist");
  EXPECT_EQ(user_error([&] { RobomimicWriter w(dir_.string(), "{}"); }),
            "cannot create dataset file '" + dir_.string() + "': it is a folder");
}

// --- Checkpoints (nn::Archive) --------------------------------------------------------------

std::shared_ptr<nn::Sequential> make_net() {
  Rng rng(7);
  auto net = std::make_shared<nn::Sequential>();
  net->push_back(std::make_shared<nn::Linear>(3, 4, rng));
  return net;
}

TEST_F(HostileHdf5Test, ACheckpointWithAMissingDatasetNamesIt) {
  const std::string ckpt = (dir_ / "net.h5").string();
  nn::save_module(*make_net(), ckpt);
  {
    H5::H5File file(ckpt, H5F_ACC_RDWR);
    file.unlink("params/0.bias");
    file.link(H5L_TYPE_SOFT, "/params/gone", "/params/0.bias");  // a dangling link in its place
  }
  const std::string message = user_error([&] { nn::load_module(*make_net(), ckpt); });
  EXPECT_EQ(message.find(ckpt + ": cannot load (1 problem"), 0u) << message;
  EXPECT_NE(message.find("parameter '0.bias' [4] of Sequential is missing (no dataset "
                         "'/params/0.bias')"),
            std::string::npos)
      << message;
}

TEST_F(HostileHdf5Test, ACheckpointWithDamagedDataNamesTheDataset) {
  const std::string ckpt = (dir_ / "net.h5").string();
  nn::save_module(*make_net(), ckpt);
  haddr_t address = 0;
  hsize_t size = 0;
  {
    // The weight again, chunked with a checksum, so that damaged bytes are detected on reading.
    H5::H5File file(ckpt, H5F_ACC_RDWR);
    file.unlink("params/0.weight");
    H5::DSetCreatPropList props;
    const hsize_t dims[2] = {4, 3};
    props.setChunk(2, dims);
    props.setFletcher32();
    H5::DataSet ds = file.createDataSet("params/0.weight", H5::PredType::IEEE_F32LE,
                                        H5::DataSpace(2, dims), props);
    const std::vector<float> values(12, 1.0f);
    ds.write(values.data(), H5::PredType::NATIVE_FLOAT);
    file.flush(H5F_SCOPE_GLOBAL);
    hsize_t offset[2];
    unsigned mask = 0;
    const H5::DataSpace space = ds.getSpace();
    ASSERT_GE(H5Dget_chunk_info(ds.getId(), space.getId(), 0, offset, &mask, &address, &size), 0);
  }
  {
    std::fstream bytes(ckpt, std::ios::in | std::ios::out | std::ios::binary);
    bytes.seekp(static_cast<std::streamoff>(address));
    const std::string garbage(size, '\x5a');
    bytes.write(garbage.data(), static_cast<std::streamsize>(garbage.size()));
  }
  EXPECT_EQ(user_error([&] { nn::load_module(*make_net(), ckpt); }),
            ckpt + ": cannot read dataset '/params/0.weight' (damaged data?)");
}

TEST_F(HostileHdf5Test, ACheckpointDatasetOfAbsurdSizeOrNoValuesIsNamed) {
  const std::string ckpt = (dir_ / "net.h5").string();
  nn::save_module(*make_net(), ckpt);
  {
    // Chunked and never written: the file stays small whatever the extent says.
    H5::H5File file(ckpt, H5F_ACC_RDWR);
    file.unlink("params/0.weight");
    H5::DSetCreatPropList props;
    const hsize_t chunk[2] = {1, 3}, dims[2] = {hsize_t{1} << 40, 3};
    props.setChunk(2, chunk);
    file.createDataSet("params/0.weight", H5::PredType::IEEE_F32LE, H5::DataSpace(2, dims), props);
  }
  EXPECT_EQ(user_error([&] { nn::load_module(*make_net(), ckpt); }),
            ckpt + ": dataset '/params/0.weight' is too large to be a tensor of this program");
  {
    H5::H5File file(ckpt, H5F_ACC_RDWR);
    file.unlink("params/0.weight");
    file.createDataSet("params/0.weight", H5::PredType::IEEE_F32LE, H5::DataSpace(H5S_NULL));
  }
  EXPECT_EQ(user_error([&] { nn::load_module(*make_net(), ckpt); }),
            ckpt + ": dataset '/params/0.weight' holds no values (an empty dataspace)");
}

// Two inputs found by tests/fuzz on which HDF5 1.10.8 itself misbehaves, reading memory it does
// not own: what follows depends on what lies there. checkpoint_segv_in_hdf5.h5 segfaults the
// library in a fresh process (TrainErrors.CheckpointThatCrashesHdf5IsOneLine); in this test
// program, after the other tests, HDF5 reports an error instead. With
// dataset_heap_overflow_in_hdf5.hdf5 it reads past a heap buffer while looking up data.env_args
// (an ASan report in the sanitizer build; a Release build reads on). Either way: one UserError
// naming the file, the crash because the read happens in a child process first.
TEST_F(HostileHdf5Test, ACheckpointThatCrashesHdf5IsOneLine) {
  const std::string ckpt = (dir_ / "net.h5").string();
  fs::copy_file(EFFLOW_TEST_DATA_DIR "/data/hostile/checkpoint_segv_in_hdf5.h5", ckpt);
  const std::string message = user_error([&] { nn::load_module(*make_net(), ckpt); });
  EXPECT_NE(message.find(ckpt), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

TEST_F(HostileHdf5Test, ADatasetThatOverflowsHdf5sBuffersIsOneLine) {
  fs::copy_file(EFFLOW_TEST_DATA_DIR "/data/hostile/dataset_heap_overflow_in_hdf5.hdf5", path_);
  const std::string message = user_error([&] { (void)RobomimicReader(path_).env_args_json(); });
  EXPECT_EQ(message.rfind(p(), 0), 0u) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

}  // namespace
}  // namespace efflow::data
