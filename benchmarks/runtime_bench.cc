// The deployed policy's control-loop cost, through the runtime's C API exactly as a robot's
// program calls it: the latency of each efflow_policy_act (p50, p90, p99, max), split into the
// calls that sample a new prediction (decisions) and the calls that return the next action of
// the executed window, and the heap allocations made inside each call (a counting operator new
// in this program sees every allocation of the process, libefflow_* included).
//   runtime_bench POLICY.efpb RECORDING.txt [--decisions N] [--nfe K] [--warmup W]
// RECORDING.txt is what `efflow export RUN --recording FILE` writes (one control step per line,
// the policy's inputs in order); its steps are replayed in a loop, with a reset (a new seed)
// whenever the recording wraps. Threads: EFFLOW_NUM_THREADS (1 for a control loop on one core).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#include "efflow/runtime/c_api.h"

namespace {

// Allocations made while `counting` is set; every allocation of the process goes through here.
std::atomic<bool> counting{false};
std::atomic<long> allocations{0};

void* counted_alloc(size_t bytes, size_t align) {
  if (counting.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
  void* p = align > alignof(std::max_align_t)
                ? std::aligned_alloc(align, (bytes + align - 1) / align * align)
                : std::malloc(bytes ? bytes : 1);
  if (!p) throw std::bad_alloc();
  return p;
}

}  // namespace

void* operator new(size_t bytes) { return counted_alloc(bytes, 0); }
void* operator new[](size_t bytes) { return counted_alloc(bytes, 0); }
void* operator new(size_t bytes, std::align_val_t align) {
  return counted_alloc(bytes, static_cast<size_t>(align));
}
void* operator new[](size_t bytes, std::align_val_t align) {
  return counted_alloc(bytes, static_cast<size_t>(align));
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { std::free(p); }

namespace {

struct Sample {
  double ms;
  long allocations;
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  return v[i];
}

void report(const char* what, const std::vector<Sample>& samples) {
  std::vector<double> ms, allocs;
  for (const Sample& s : samples) {
    ms.push_back(s.ms);
    allocs.push_back(static_cast<double>(s.allocations));
  }
  std::printf(
      "%-10s %7zu calls  ms p50 %.4f  p90 %.4f  p99 %.4f  max %.4f   allocations per call "
      "p50 %.0f  max %.0f\n",
      what, samples.size(), quantile(ms, 0.5), quantile(ms, 0.9), quantile(ms, 0.99),
      quantile(ms, 1.0), quantile(allocs, 0.5), quantile(allocs, 1.0));
}

// The latency histogram of the decisions: counts per bucket of 0.1 ms up to 5 ms, then the rest.
void histogram(const std::vector<Sample>& samples) {
  constexpr int kBuckets = 50;
  std::vector<int> counts(kBuckets + 1, 0);
  for (const Sample& s : samples) counts[std::min(kBuckets, static_cast<int>(s.ms / 0.1))]++;
  std::printf("decision latency histogram (0.1 ms buckets):\n");
  for (int b = 0; b <= kBuckets; ++b) {
    if (counts[b] == 0) continue;
    if (b == kBuckets) {
      std::printf("  >= %.1f ms  %d\n", kBuckets * 0.1, counts[b]);
    } else {
      std::printf("  %.1f-%.1f ms  %d\n", b * 0.1, (b + 1) * 0.1, counts[b]);
    }
  }
}

std::vector<std::vector<float>> read_recording(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::vector<std::vector<float>> steps;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::vector<float> values;
    for (float v; fields >> v;) values.push_back(v);
    steps.push_back(std::move(values));
  }
  if (steps.empty()) throw std::runtime_error(path + ": no control steps");
  return steps;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The runtime's act() latency and allocations through the C API"};
  std::string bundle_path, recording_path;
  int decisions = 1000, nfe = 0, warmup = 20;
  app.add_option("policy", bundle_path, "Policy bundle (efflow export)")->required();
  app.add_option("recording", recording_path, "Recorded observations (efflow export --recording)")
      ->required();
  app.add_option("--decisions", decisions, "Decisions to time (after the warm-up)")
      ->check(CLI::Range(1, 10000000));
  app.add_option("--nfe", nfe, "NFE (default: the bundle's)")->check(CLI::Range(0, 10000));
  app.add_option("--warmup", warmup, "Decisions before timing starts")
      ->check(CLI::Range(1, 100000));
  CLI11_PARSE(app, argc, argv);

  char error[1024];
  efflow_policy* policy = nullptr;
  if (efflow_policy_open(bundle_path.c_str(), &policy, error, sizeof error) != EFFLOW_OK) {
    std::fprintf(stderr, "runtime_bench: %s\n", error);
    return 2;
  }
  auto check = [&](efflow_status status, const char* what) {
    if (status == EFFLOW_OK) return;
    std::fprintf(stderr, "runtime_bench: %s: %s\n", what, efflow_policy_error(policy));
    std::exit(1);
  };
  std::vector<std::vector<float>> steps;
  try {
    steps = read_recording(recording_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "runtime_bench: %s\n", e.what());
    return 2;
  }
  size_t inputs = 0, action_dim = 0, chunk = 0;
  check(efflow_policy_input_count(policy, &inputs), "input_count");
  check(efflow_policy_action_dim(policy, &action_dim), "action_dim");
  check(efflow_policy_chunk_length(policy, &chunk), "chunk_length");
  std::vector<const char*> names(inputs);
  std::vector<size_t> counts(inputs);
  size_t total = 0;
  for (size_t i = 0; i < inputs; ++i) {
    efflow_dtype dtype;
    check(efflow_policy_input(policy, i, &names[i], &dtype, nullptr, nullptr, &counts[i]), "input");
    total += counts[i];
  }
  for (const auto& step : steps) {
    if (step.size() != total) {
      std::fprintf(stderr, "runtime_bench: %s: a step of %zu values; the policy takes %zu\n",
                   recording_path.c_str(), step.size(), total);
      return 2;
    }
  }
  if (nfe > 0) check(efflow_policy_set_nfe(policy, nfe), "set_nfe");
  int used_nfe = 0;
  check(efflow_policy_nfe(policy, &used_nfe), "nfe");

  std::vector<double> action(action_dim);
  std::vector<Sample> decided, executed;
  const long calls = static_cast<long>(decisions + warmup) * static_cast<long>(chunk);
  uint64_t seed = 0;
  size_t at = 0;
  check(efflow_policy_reset(policy, seed), "reset");
  for (long call = 0; call < calls; ++call) {
    if (at == steps.size()) {  // a new episode when the recording wraps
      at = 0;
      check(efflow_policy_reset(policy, ++seed), "reset");
    }
    const std::vector<float>& step = steps[at++];
    size_t offset = 0;
    for (size_t i = 0; i < inputs; ++i) {
      check(efflow_policy_set_input_f32(policy, names[i], step.data() + offset, counts[i]),
            "set_input");
      offset += counts[i];
    }
    allocations = 0;
    counting = true;
    const auto start = std::chrono::steady_clock::now();
    const efflow_status status = efflow_policy_act(policy, action.data(), action.size());
    const auto stop = std::chrono::steady_clock::now();
    counting = false;
    check(status, "act");
    // The runtime decides on the first call of an episode and then every `chunk` calls.
    const bool decision = (at - 1) % chunk == 0;
    if (call < static_cast<long>(warmup) * static_cast<long>(chunk)) continue;
    const Sample sample{std::chrono::duration<double, std::milli>(stop - start).count(),
                        allocations.load()};
    (decision ? decided : executed).push_back(sample);
  }
  const char* threads = std::getenv("EFFLOW_NUM_THREADS");
  std::printf("%s: %zu inputs, chunk %zu, NFE %d, threads %s, %zu recorded steps\n",
              bundle_path.c_str(), inputs, chunk, used_nfe, threads ? threads : "(default)",
              steps.size());
  report("decision", decided);
  report("executed", executed);
  histogram(decided);
  efflow_policy_close(policy);
  return 0;
}
