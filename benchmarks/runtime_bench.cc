// The deployed policy's control-loop cost, through the runtime's C API exactly as a robot's
// program calls it: the latency of each efflow_policy_act (p50, p90, p99, max), split into the
// calls that sample a new prediction (decisions) and the calls that return the next action of
// the executed window, and the heap allocations made inside each call (a counting operator new
// in this program sees every allocation of the process, libefflow_* included).
//   runtime_bench POLICY.efpb RECORDING.txt [--decisions N] [--nfe K] [--warmup W] [--sites D]
// --sites D prints where the allocations of D decisions come from (their call stacks).
// RECORDING.txt is what `efflow export RUN --recording FILE` writes (one control step per line,
// the policy's inputs in order); its steps are replayed in a loop, with a reset (a new seed)
// whenever the recording wraps. Threads: EFFLOW_NUM_THREADS (1 for a control loop on one core).
#include <cxxabi.h>
#include <dlfcn.h>
#include <execinfo.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#include "efflow/runtime/c_api.h"

// glibc's allocator under its own names: this program's malloc family below counts and forwards.
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
}

namespace {

// Heap allocations made while `counting` is set. The program defines malloc, calloc, realloc
// and the aligned allocators, so every allocation of the process comes through here: operator
// new (libstdc++ calls malloc), Eigen's aligned buffers and libefflow_*'s own.
std::atomic<bool> counting{false};
std::atomic<long> allocations{0};

// With --sites: the call stacks of the counted allocations of the first timed decisions, kept in
// a fixed buffer (recording must not allocate), resolved and tallied after the run.
constexpr int kSiteFrames = 6;
constexpr int kSkippedFrames = 4;  // room for malloc and operator new above the caller
constexpr size_t kMaxSites = 1 << 16;
std::atomic<bool> recording_sites{false};
std::atomic<size_t> site_count{0};
void* sites[kMaxSites][kSiteFrames + kSkippedFrames];
thread_local bool in_hook = false;  // backtrace() inside the hook is not counted again

void count_allocation() {
  if (!counting.load(std::memory_order_relaxed) || in_hook) return;
  allocations.fetch_add(1, std::memory_order_relaxed);
  if (!recording_sites.load(std::memory_order_relaxed)) return;
  const size_t i = site_count.fetch_add(1, std::memory_order_relaxed);
  if (i >= kMaxSites) return;
  in_hook = true;
  void* frames[kSiteFrames + kSkippedFrames + 1] = {};
  const int n = ::backtrace(frames, kSiteFrames + kSkippedFrames + 1);
  // Frame 0 is the allocation function of this program.
  for (int f = 0; f < kSiteFrames + kSkippedFrames; ++f) {
    sites[i][f] = f + 1 < n ? frames[f + 1] : nullptr;
  }
  in_hook = false;
}

}  // namespace

extern "C" {
void* malloc(size_t bytes) {
  count_allocation();
  return __libc_malloc(bytes);
}
void* calloc(size_t n, size_t bytes) {
  count_allocation();
  return __libc_calloc(n, bytes);
}
void* realloc(void* p, size_t bytes) {
  count_allocation();
  return __libc_realloc(p, bytes);
}
void* memalign(size_t align, size_t bytes) {
  count_allocation();
  return __libc_memalign(align, bytes);
}
void* aligned_alloc(size_t align, size_t bytes) {
  count_allocation();
  return __libc_memalign(align, bytes);
}
int posix_memalign(void** out, size_t align, size_t bytes) {
  count_allocation();
  void* p = __libc_memalign(align, bytes);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
}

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

// One frame as "function (library)", demangled and without its arguments.
std::string frame_name(void* address) {
  Dl_info info{};
  if (address == nullptr) return "-";
  if (::dladdr(address, &info) == 0 || info.dli_sname == nullptr) {
    const char* lib = info.dli_fname ? std::strrchr(info.dli_fname, '/') : nullptr;
    return std::string("? (") + (lib ? lib + 1 : "?") + ")";
  }
  int status = 0;
  char* demangled = abi::__cxa_demangle(info.dli_sname, nullptr, nullptr, &status);
  std::string name = status == 0 && demangled ? demangled : info.dli_sname;
  std::free(demangled);
  if (name.size() > 110) name = name.substr(0, 107) + "...";
  return name;
}

bool is_allocator_frame(const std::string& name) {
  for (const char* allocator : {"operator new", "? (libstdc++", "malloc", "calloc", "realloc",
                                "aligned_alloc", "posix_memalign", "memalign"}) {
    if (name.rfind(allocator, 0) == 0) return true;
  }
  return false;
}

// The recorded allocations grouped by their first `depth` frames, most frequent first.
void report_sites(size_t decisions, int depth) {
  const size_t n = std::min(site_count.load(), kMaxSites);
  std::map<std::string, long> tally;
  for (size_t i = 0; i < n; ++i) {
    // The caller: the first frame that is not an allocation function of libstdc++.
    int first = 0;
    while (first < kSkippedFrames && is_allocator_frame(frame_name(sites[i][first]))) ++first;
    std::string key;
    for (int f = first; f < first + depth; ++f) key += "\n      " + frame_name(sites[i][f]);
    tally[key]++;
  }
  std::vector<std::pair<long, std::string>> sorted;
  for (auto& [key, count] : tally) sorted.emplace_back(count, key);
  std::sort(sorted.rbegin(), sorted.rend());
  std::printf("allocation sites of %zu decisions (%zu allocations; per decision, by call stack):\n",
              decisions, n);
  for (size_t i = 0; i < sorted.size() && i < 40; ++i) {
    std::printf("  %6.1f%s\n", static_cast<double>(sorted[i].first) / decisions,
                sorted[i].second.c_str());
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
  int site_decisions = 0, site_depth = 3;
  app.add_option("--sites", site_decisions,
                 "Print the call stacks of the allocations of this many timed decisions")
      ->check(CLI::Range(0, 1000));
  app.add_option("--site-depth", site_depth, "Frames per call stack of --sites")
      ->check(CLI::Range(1, kSiteFrames));
  CLI11_PARSE(app, argc, argv);
  {  // backtrace() loads libgcc_s on its first call: not inside a counted call
    void* frames[2];
    ::backtrace(frames, 2);
  }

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
    const bool timed = call >= static_cast<long>(warmup) * static_cast<long>(chunk);
    // The runtime decides on the first call of an episode and then every `chunk` calls.
    const bool decision = (at - 1) % chunk == 0;
    recording_sites = timed && decision && static_cast<int>(decided.size()) < site_decisions;
    allocations = 0;
    counting = true;
    const auto start = std::chrono::steady_clock::now();
    const efflow_status status = efflow_policy_act(policy, action.data(), action.size());
    const auto stop = std::chrono::steady_clock::now();
    counting = false;
    check(status, "act");
    if (!timed) continue;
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
  if (site_decisions > 0) {
    report_sites(std::min<size_t>(site_decisions, decided.size()), site_depth);
  }
  efflow_policy_close(policy);
  return 0;
}
