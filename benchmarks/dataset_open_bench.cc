// What opening a dataset costs now that RobomimicReader reads the whole file once in a child
// process first (core/tensor/child_process.h): the constructor's time (the child's pass, then
// this process's open), and for comparison reading every obs/ key of every demo afterwards.
//   build/benchmarks/dataset_open_bench FILE [--repeats N]
// EFFLOW_IN_PROCESS_READS=1 makes the same pass in this process instead of a child.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <string>

#include "efflow/data/robomimic.h"

int main(int argc, char** argv) {
  CLI::App app{"Time to open a robomimic dataset and to read its observations"};
  std::string file;
  int repeats = 2;
  app.add_option("FILE", file, "robomimic-layout HDF5 dataset")->required();
  app.add_option("--repeats", repeats, "Rounds")->check(CLI::Range(1, 100));
  CLI11_PARSE(app, argc, argv);
  using clock = std::chrono::steady_clock;
  const auto seconds = [](clock::time_point a, clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  };
  try {
    for (int r = 0; r < repeats; ++r) {
      const auto start = clock::now();
      const efflow::data::RobomimicReader reader(file);
      const auto opened = clock::now();
      size_t bytes = 0;
      for (const std::string& demo : reader.demo_names()) {
        for (const std::string& key : reader.obs_keys(demo)) {
          const efflow::data::Array a = reader.read(demo, "obs/" + key);
          bytes += a.bytes.size() + a.values.size() * sizeof(double);
        }
      }
      std::printf("open %.3f s, then every obs/ key %.3f s (%zu MiB)\n", seconds(start, opened),
                  seconds(opened, clock::now()), bytes >> 20);
    }
  } catch (const efflow::UserError& error) {
    std::fprintf(stderr, "dataset_open_bench: error: %s\n", error.what());
    return 2;
  }
  return 0;
}
