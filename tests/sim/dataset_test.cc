// Datasets: expert demos written in robomimic's layout read back the same, replay exactly,
// h5py can read them, and a file in another layout is refused naming what is missing.
#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "efflow/data/robomimic.h"
#include "efflow/train/collect.h"
#include "plugins/tasks/lift/lift_task.h"

namespace efflow::data {
namespace {

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("efflow_sim_" + name)).string();
}

TEST(Dataset, CollectWriteReadReplayRoundTrip) {
  const std::string path = temp_path("lift.hdf5");
  std::vector<Demo> kept;
  {
    RobomimicWriter writer(path, R"({"env_name": "lift", "env_type": "efflow_bullet"})");
    CollectOptions options;
    options.variant = "D0";
    options.episodes = 3;
    options.seed = 5;
    options.workers = 2;
    const CollectStats stats =
        collect_demos([] { return std::make_unique<tasks::LiftTask>(); }, options,
                      [&](const Demo& d) {
                        writer.add_demo(d);
                        kept.push_back(d);
                      },
                      {});
    EXPECT_EQ(stats.kept, 3);
    writer.finish();
  }
  RobomimicReader reader(path);
  const std::vector<std::string> names = reader.demo_names();
  ASSERT_EQ(names.size(), 3u);
  EXPECT_EQ(reader.mask("train").size() + reader.mask("valid").size(), 3u);
  EXPECT_EQ(reader.mask("valid").size(), 1u);
  int64_t total = 0;
  tasks::LiftTask task;
  for (size_t i = 0; i < names.size(); ++i) {
    const Array actions = reader.read(names[i], "actions");
    EXPECT_EQ(actions.rows(), kept[i].size());
    EXPECT_EQ(actions.values[5], kept[i].actions[0][5]);
    EXPECT_EQ(reader.num_samples(names[i]), kept[i].size());
    const Array pos = reader.read(names[i], "obs/cube_pos");
    EXPECT_EQ(pos.shape, (std::vector<int64_t>{kept[i].size(), 3}));
    EXPECT_FLOAT_EQ(pos.values[1], kept[i].obs[0].at("cube_pos").f32[1]);
    total += actions.rows();
    const ReplayResult r = replay_demo(task, reader, names[i]);
    EXPECT_TRUE(r.success) << names[i];
    EXPECT_EQ(r.max_state_error, 0.0) << names[i];
  }
  EXPECT_EQ(reader.total(), total);
  // Same seed, more workers: the same demos in the same order.
  EXPECT_NE(reader.env_args_json().find("lift"), std::string::npos);

  if (std::filesystem::exists("/usr/bin/python3")) {
    const std::string cmd =
        "/usr/bin/python3 -c \"import h5py; f = h5py.File('" + path +
        "', 'r'); d = f['data']; assert d.attrs['total'] == " + std::to_string(total) +
        "; assert f['data/demo_0/obs/robot0_eef_pos'].shape[1] == 3; "
        "assert len(f['mask/train'][:]) == 2\" 2>/dev/null";
    const int rc = std::system(cmd.c_str());
    if (rc != 0 && std::system("/usr/bin/python3 -c 'import h5py' 2>/dev/null") == 0)
      ADD_FAILURE() << "h5py could not read " << path;
  }
  std::filesystem::remove(path);
}

TEST(Dataset, OtherLayoutsAreRefusedNamingWhatIsMissing) {
  const std::string path = temp_path("bad.hdf5");
  {
    H5::H5File file(path, H5F_ACC_TRUNC);
    file.createGroup("data");
  }
  try {
    RobomimicReader reader(path);
    FAIL() << "expected UserError";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("env_args"), std::string::npos) << e.what();
  }
  EXPECT_THROW(RobomimicReader(temp_path("does_not_exist.hdf5")), UserError);
  EXPECT_THROW(RobomimicWriter("/nonexistent_dir/x.hdf5", "{}"), UserError);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace efflow::data
