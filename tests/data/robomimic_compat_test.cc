// robomimic-layout files as robomimic and h5py write them, not as RobomimicWriter does: float64
// datasets, masks as fixed-length ('S' arrays) and variable-length ASCII or UTF-8 strings, demo
// numbers with gaps, extra groups, and no next_obs, rewards, states, total or env_args. The
// files are made here with the HDF5 C++ API (the types h5py 3 chooses) so that the test needs
// no Python.
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "../support/user_error.h"
#include "efflow/data/robomimic.h"
#include "efflow/data/sequence_dataset.h"

namespace efflow::data {
namespace {

// Action i of step t of demo d. The 1e-9 is lost in float32, so a read through float32 shows.
double action(int d, int t, int i) { return 100 * d + t + 0.1 * i + 1e-9; }
double eef(int d, int t, int i) { return -(100 * d + t) - 0.01 * i; }

void write_f64(H5::Group& g, const std::string& name, const std::vector<hsize_t>& dims,
               const std::vector<double>& values) {
  H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
  H5::DataSet ds = g.createDataSet(name, H5::PredType::IEEE_F64LE, space);  // numpy float64
  ds.write(values.data(), H5::PredType::NATIVE_DOUBLE);
}

// [length, cols] of f(d, t, i).
void write_rows(H5::Group& g, const std::string& name, int d, int length, int cols,
                double (*f)(int, int, int)) {
  std::vector<double> v;
  for (int t = 0; t < length; ++t)
    for (int i = 0; i < cols; ++i) v.push_back(f(d, t, i));
  write_f64(g, name, {static_cast<hsize_t>(length), static_cast<hsize_t>(cols)}, v);
}

// h5py's numpy bool: an enum {FALSE = 0, TRUE = 1} over int8.
void write_bools(H5::Group& g, const std::string& name, const std::vector<int8_t>& values) {
  H5::EnumType type(H5::PredType::NATIVE_INT8);
  int8_t no = 0, yes = 1;  // insert() takes void*
  type.insert("FALSE", &no);
  type.insert("TRUE", &yes);
  const hsize_t dims[1] = {values.size()};
  H5::DataSet ds = g.createDataSet(name, type, H5::DataSpace(1, dims));
  ds.write(values.data(), type);
}

// np.array(names, dtype="S<width>") (NULL-padded ASCII), or space-padded like Fortran's.
void write_fixed_names(H5::Group& g, const std::string& name, const std::vector<std::string>& names,
                       size_t width, H5T_str_t pad = H5T_STR_NULLPAD) {
  std::vector<char> buffer(names.size() * width, pad == H5T_STR_SPACEPAD ? ' ' : '\0');
  for (size_t i = 0; i < names.size(); ++i)
    std::copy(names[i].begin(), names[i].end(), buffer.begin() + i * width);
  H5::StrType type(H5::PredType::C_S1, width);
  type.setStrpad(pad);
  const hsize_t dims[1] = {names.size()};
  H5::DataSet ds = g.createDataSet(name, type, H5::DataSpace(1, dims));
  ds.write(buffer.data(), type);
}

// h5py's str lists (UTF-8) and string_dtype("ascii") (ASCII): variable-length strings.
void write_vlen_names(H5::Group& g, const std::string& name, const std::vector<std::string>& names,
                      H5T_cset_t cset) {
  std::vector<const char*> pointers;
  for (const std::string& n : names) pointers.push_back(n.c_str());
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  type.setCset(cset);
  const hsize_t dims[1] = {names.size()};
  H5::DataSet ds = g.createDataSet(name, type, H5::DataSpace(1, dims));
  ds.write(pointers.data(), type);
}

template <class T>
void write_int_attr(H5::H5Object& object, const std::string& name, T value,
                    const H5::PredType& file_type, const H5::PredType& mem_type) {
  object.createAttribute(name, file_type, H5::DataSpace(H5S_SCALAR)).write(mem_type, &value);
}

class RobomimicCompatTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // One file per test and process: CTest runs this fixture's tests in parallel.
    const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    path_ = (std::filesystem::temp_directory_path() /
             ("efflow_compat_" + test + "_" + std::to_string(getpid()) + ".hdf5"))
                .string();
  }
  void TearDown() override { std::filesystem::remove(path_); }

  // What robomimic's dataset_states_to_obs.py and split_train_val.py leave, minus what the
  // reader must not need: demos 11, 0 and 2 (created in that order; HDF5 lists them by name,
  // demo_0, demo_11, demo_2), float64 actions and obs, an action_dict group, no next_obs,
  // rewards, states, data.total or data.env_args. demo_0 alone has obs/cube_pos.
  void write_h5py_file() {
    H5::H5File file(path_, H5F_ACC_TRUNC);
    H5::Group data = file.createGroup("data");
    file.createGroup("data/meta");     // not a demo
    file.createGroup("data/demo_1a");  // not a demo either
    const int lengths[12] = {3, 0, 4, 0, 0, 0, 0, 0, 0, 0, 0, 2};
    for (int d : {11, 0, 2}) {
      H5::Group g = data.createGroup("demo_" + std::to_string(d));
      if (d == 11)
        write_int_attr<int32_t>(g, "num_samples", 2, H5::PredType::STD_I32LE,
                                H5::PredType::NATIVE_INT32);
      if (d == 0)
        write_int_attr<int64_t>(g, "num_samples", 3, H5::PredType::STD_I64LE,
                                H5::PredType::NATIVE_INT64);
      // demo_2 has no num_samples: its length is that of its actions.
      write_rows(g, "actions", d, lengths[d], 3, action);
      H5::Group obs = g.createGroup("obs");
      write_rows(obs, "robot0_eef_pos", d, lengths[d], 3, eef);
      write_rows(obs, "object", d, lengths[d], 2, action);
      if (d == 0) {
        write_rows(obs, "cube_pos", d, lengths[d], 3, eef);
        H5::Group dict = g.createGroup("action_dict");
        write_rows(dict, "abs_pos", d, lengths[d], 3, eef);
        write_bools(g, "dones", {0, 0, 1});
      }
    }
    H5::Group mask = file.createGroup("mask");
    write_fixed_names(mask, "train", {"demo_11", "demo_0"}, 8);
    write_vlen_names(mask, "valid", {"demo_2"}, H5T_CSET_ASCII);
    write_vlen_names(mask, "all", {"demo_0", "demo_2", "demo_11"}, H5T_CSET_UTF8);
    write_fixed_names(mask, "exact_width", {"demo_11", "demo_2"}, 7);  // no room for a NUL
    write_fixed_names(mask, "spaced", {"demo_2", "demo_11"}, 10, H5T_STR_SPACEPAD);
  }

  std::string path_;
};

TEST_F(RobomimicCompatTest, DemosGoByNumberAndFloat64ComesBackExactly) {
  write_h5py_file();
  const RobomimicReader reader(path_);
  EXPECT_EQ(reader.demo_names(), (std::vector<std::string>{"demo_0", "demo_2", "demo_11"}));
  const Array a = reader.read("demo_11", "actions");
  ASSERT_EQ(a.shape, (std::vector<int64_t>{2, 3}));
  ASSERT_EQ(a.values.size(), 6u);
  EXPECT_TRUE(a.bytes.empty());
  for (int t = 0; t < 2; ++t)
    for (int i = 0; i < 3; ++i) EXPECT_EQ(a.values[t * 3 + i], action(11, t, i)) << t << " " << i;
  const Array pos = reader.read("demo_2", "obs/robot0_eef_pos");
  ASSERT_EQ(pos.shape, (std::vector<int64_t>{4, 3}));
  EXPECT_EQ(pos.values[3 * 3 + 2], eef(2, 3, 2));
  // Extra groups are there when asked for, and nothing else needs them.
  EXPECT_TRUE(reader.has("demo_0", "action_dict/abs_pos"));
  EXPECT_EQ(reader.read("demo_0", "action_dict/abs_pos").values[4], eef(0, 1, 1));
  EXPECT_FALSE(reader.has("demo_0", "next_obs/robot0_eef_pos"));
  EXPECT_FALSE(reader.has("demo_0", "action_dict"));  // a group, not a dataset
  EXPECT_FALSE(reader.has("demo_2", "obs/cube_pos"));
  EXPECT_FALSE(reader.has("demo_5", "actions"));
  EXPECT_EQ(reader.obs_keys("demo_0"),
            (std::vector<std::string>{"cube_pos", "object", "robot0_eef_pos"}));
  // numpy bool (an HDF5 enum) reads as 0 / 1.
  const Array dones = reader.read("demo_0", "dones");
  EXPECT_EQ(dones.values, (std::vector<double>{0, 0, 1}));
  // num_samples as int32, as int64, and counted from the actions; total summed from them.
  EXPECT_EQ(reader.num_samples("demo_11"), 2);
  EXPECT_EQ(reader.num_samples("demo_0"), 3);
  EXPECT_EQ(reader.num_samples("demo_2"), 4);
  EXPECT_EQ(reader.total(), 9);
}

TEST_F(RobomimicCompatTest, MasksOfEveryStringKind) {
  write_h5py_file();
  const RobomimicReader reader(path_);
  EXPECT_EQ(reader.mask("train"), (std::vector<std::string>{"demo_11", "demo_0"}));
  EXPECT_EQ(reader.mask("valid"), (std::vector<std::string>{"demo_2"}));
  EXPECT_EQ(reader.mask("all"), (std::vector<std::string>{"demo_0", "demo_2", "demo_11"}));
  EXPECT_EQ(reader.mask("exact_width"), (std::vector<std::string>{"demo_11", "demo_2"}));
  EXPECT_EQ(reader.mask("spaced"), (std::vector<std::string>{"demo_2", "demo_11"}));
}

TEST_F(RobomimicCompatTest, SequenceWindowsOverAnH5pyFile) {
  write_h5py_file();
  const RobomimicReader reader(path_);
  SequenceOptions o;
  o.horizon = 2;
  o.pad_before = 0;
  o.pad_after = 0;
  o.mask = "";
  const SequenceDataset all(reader, {"actions", "obs/robot0_eef_pos"}, o);
  EXPECT_EQ(all.demos(), (std::vector<std::string>{"demo_0", "demo_2", "demo_11"}));
  ASSERT_EQ(all.size(), 2 + 3 + 1);  // windows of 2 steps in demos of 3, 4 and 2
  EXPECT_EQ(all.window(5), (std::pair<int, int64_t>{2, 0}));
  const std::vector<int64_t> pick{4, 5};  // demo_2 from step 2, demo_11 from step 0
  const TensorDict b = all.batch(pick);
  ASSERT_EQ(b.at("actions").shape(), (Shape{2, 2, 3}));
  const float* a = b.at("actions").data<float>();
  EXPECT_EQ(a[(0 * 2 + 1) * 3 + 2], static_cast<float>(action(2, 3, 2)));
  EXPECT_EQ(a[(1 * 2 + 0) * 3 + 1], static_cast<float>(action(11, 0, 1)));
  const float* p = b.at("obs/robot0_eef_pos").data<float>();
  EXPECT_EQ(p[(1 * 2 + 1) * 3 + 0], static_cast<float>(eef(11, 1, 0)));
  // The fixed-length mask keeps its stored order; the variable-length one picks demo_2.
  o.mask = "train";
  EXPECT_EQ(SequenceDataset(reader, {"actions"}, o).demos(),
            (std::vector<std::string>{"demo_11", "demo_0"}));
  o.mask = "valid";
  EXPECT_EQ(SequenceDataset(reader, {"actions"}, o).size(), 3);
}

using test_support::user_error;

TEST_F(RobomimicCompatTest, WhatIsMissingIsNamedOnOneLine) {
  write_h5py_file();
  const RobomimicReader reader(path_);
  const std::string p = "'" + path_ + "': ";
  SequenceOptions o;
  o.horizon = 2;
  o.pad_before = 0;
  o.pad_after = 0;
  o.mask = "";
  // demo_0 has obs/cube_pos, demo_2 (the next by number) has not.
  EXPECT_EQ(user_error([&] {
              SequenceDataset(reader, {"actions", "obs/cube_pos"}, o);
            }),
            p + "data/demo_2 has no dataset 'obs/cube_pos' (it has: obs/object, "
                "obs/robot0_eef_pos)");
  EXPECT_EQ(user_error([&] { reader.read("demo_2", "states"); }),
            p + "data/demo_2 has no dataset 'states' (it has: actions, obs/)");
  EXPECT_EQ(user_error([&] { reader.read("demo_0", "next_obs/robot0_eef_pos"); }),
            p + "data/demo_0 has no dataset 'next_obs/robot0_eef_pos' (it has: action_dict/, "
                "actions, dones, obs/)");
  EXPECT_EQ(user_error([&] { reader.read("demo_7", "actions"); }),
            p + "there is no group 'data/demo_7' (data has: demo_0, demo_2, demo_11)");
  EXPECT_EQ(user_error([&] { reader.env_args_json(); }),
            p + "group 'data' has no attribute 'env_args' (the environment's JSON description)");
  EXPECT_EQ(user_error([&] { reader.mask("test"); }),
            p + "no dataset 'mask/test' (mask has: all, exact_width, spaced, train, valid)");
  EXPECT_EQ(user_error([&] { reader.obs_keys("demo_1"); }),
            p + "there is no group 'data/demo_1' (data has: demo_0, demo_2, demo_11)");
}

TEST_F(RobomimicCompatTest, EnvArgsAndTotalAreReadAsStored) {
  {
    H5::H5File file(path_, H5F_ACC_TRUNC);
    H5::Group data = file.createGroup("data");
    // np.bytes_: a fixed-length ASCII attribute, not the variable-length one h5py uses for str.
    const std::string json = R"({"env_name": "lift"})";
    H5::StrType type(H5::PredType::C_S1, json.size());
    data.createAttribute("env_args", type, H5::DataSpace(H5S_SCALAR)).write(type, json);
    write_int_attr<int64_t>(data, "total", 123, H5::PredType::STD_I64LE,
                            H5::PredType::NATIVE_INT64);
    // A string where a number belongs.
    H5::Group g = data.createGroup("demo_4");
    H5::StrType text(H5::PredType::C_S1, 5);
    g.createAttribute("num_samples", text, H5::DataSpace(H5S_SCALAR))
        .write(text, std::string("three"));
    write_vlen_names(g, "actions", {"up", "down"}, H5T_CSET_UTF8);
  }
  const RobomimicReader reader(path_);
  EXPECT_EQ(reader.env_args_json(), R"({"env_name": "lift"})");
  EXPECT_EQ(reader.total(), 123);
  EXPECT_EQ(reader.demo_names(), std::vector<std::string>{"demo_4"});
  const std::string p = "'" + path_ + "': ";
  EXPECT_EQ(user_error([&] { reader.num_samples("demo_4"); }),
            p + "attribute 'data/demo_4.num_samples' is not a single number");
  EXPECT_EQ(user_error([&] { reader.read("demo_4", "actions"); }),
            p + "dataset 'data/demo_4/actions' holds strings, not numbers");
  EXPECT_EQ(user_error([&] { reader.mask("train"); }),
            p + "no dataset 'mask/train' (the file has no group 'mask')");
}

TEST_F(RobomimicCompatTest, FilesOfAnotherLayoutAreRefused) {
  {
    H5::H5File file(path_, H5F_ACC_TRUNC);
    file.createGroup("observations");
  }
  EXPECT_EQ(user_error([&] { RobomimicReader r(path_); }),
            "'" + path_ + "' is not a robomimic dataset: missing group 'data'");
  {
    H5::H5File file(path_, H5F_ACC_TRUNC);
    file.createGroup("data");
    file.createGroup("data/episode_0");
  }
  EXPECT_EQ(user_error([&] { RobomimicReader r(path_); }),
            "'" + path_ +
                "' is not a robomimic dataset: group 'data' has no demo_<i> groups and no "
                "attribute 'env_args'");
  // No demos, but saying what it is: a dataset nothing was collected into.
  {
    H5::H5File file(path_, H5F_ACC_TRUNC);
    H5::Group data = file.createGroup("data");
    H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
    data.createAttribute("env_args", type, H5::DataSpace(H5S_SCALAR))
        .write(type, std::string("{}"));
  }
  const RobomimicReader empty(path_);
  EXPECT_TRUE(empty.demo_names().empty());
  EXPECT_EQ(empty.total(), 0);
  EXPECT_EQ(empty.env_args_json(), "{}");
}

}  // namespace
}  // namespace efflow::data
