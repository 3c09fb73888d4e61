#include "efflow/lab/sweep.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "efflow/base/atomic_file.h"
#include "efflow/registry/schema.h"
#include "efflow/train/evaluate.h"
#include "efflow/train/experiment.h"
#include "efflow/train/trainer.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

// A value as override text (YAML flow style), e.g. 3, fabo, [16, 32], {type: ddim}.
std::string flow_text(const ConfigNode& node) {
  if (node.is_list()) {
    std::string s = "[";
    for (size_t i = 0; i < node.size(); ++i) s += (i ? ", " : "") + flow_text(node[i]);
    return s + "]";
  }
  if (node.is_map()) {
    std::string s = "{";
    for (size_t i = 0; i < node.size(); ++i) {
      s += (i ? ", " : "") + node.key(i) + ": " + flow_text(node[i]);
    }
    return s + "}";
  }
  const std::string& text = node.text();
  if (text.find_first_of(",:[]{}#&*!|>'\"%@` ") != std::string::npos) {
    std::string quoted = "\"";
    for (char c : text)
      quoted += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
    return quoted + "\"";
  }
  return text;
}

// The label of a grid key in job names: its last part, or the block's name for a plugin type
// ("train.seed" -> "seed", "policy.objective.type" -> "objective", "policy" -> "policy").
std::string short_key(std::string key) {
  if (key.size() > 5 && key.compare(key.size() - 5, 5, ".type") == 0) key.resize(key.size() - 5);
  const size_t dot = key.rfind('.');
  return dot == std::string::npos ? key : key.substr(dot + 1);
}

std::string job_name(int index, const std::vector<std::pair<std::string, std::string>>& labels) {
  char prefix[16];
  std::snprintf(prefix, sizeof prefix, "%03d", index);
  std::string name = prefix;
  for (const auto& [key, value] : labels) {
    // Appended piece by piece: GCC 12 warns (-Wrestrict, falsely) on "_" + string + "=".
    name += '_';
    name += short_key(key);
    name += '=';
    for (char c : value)
      name += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_')
                  ? c
                  : '-';
  }
  return name.size() > 96 ? name.substr(0, 96) : name;
}

// Sweep files nest keys as config files do ({train: {seed: [0, 1]}} is the key train.seed):
// the leaves of `node` (the first non-map values) with their dotted paths, in file order.
void flatten(const ConfigNode& node, const std::string& prefix,
             std::vector<std::pair<std::string, const ConfigNode*>>& out) {
  for (size_t i = 0; i < node.size(); ++i) {
    const std::string path = prefix.empty() ? node.key(i) : prefix + "." + node.key(i);
    if (node[i].is_map() && node[i].size() > 0) {
      flatten(node[i], path, out);
    } else {
      out.emplace_back(path, &node[i]);
    }
  }
}

// The grid's keys in file order with their values as override text.
struct Grid {
  std::vector<std::string> keys;
  std::vector<std::vector<std::string>> values;
};

Grid read_grid(const ConfigNode& grid) {
  if (!grid.is_map() || grid.size() == 0) grid.fail("expected a map of keys to lists of values");
  std::vector<std::pair<std::string, const ConfigNode*>> leaves;
  flatten(grid, "", leaves);
  Grid g;
  for (const auto& [key, list] : leaves) {
    if (!list->is_list() || list->size() == 0) list->fail("expected a non-empty list of values");
    std::vector<std::string> values;
    for (size_t j = 0; j < list->size(); ++j) {
      values.push_back(flow_text((*list)[j]));
      if (std::find(values.begin(), values.end() - 1, values.back()) != values.end() - 1) {
        (*list)[j].fail("'" + values.back() + "' is already a value of " + key +
                        " (it would train the same jobs twice)");
      }
    }
    g.keys.push_back(key);
    g.values.push_back(std::move(values));
  }
  return g;
}

std::vector<std::pair<std::string, std::string>> read_assignments(const ConfigNode& map) {
  if (!map.is_map()) map.fail("expected a map of config keys to values");
  std::vector<std::pair<std::string, const ConfigNode*>> leaves;
  flatten(map, "", leaves);
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [key, value] : leaves) out.emplace_back(key, flow_text(*value));
  return out;
}

SweepResources read_resources(const ConfigNode& node) {
  if (!node.is_map()) node.fail("expected a map (threads, memory_mb, time_min, max_parallel)");
  SweepResources r;
  for (size_t i = 0; i < node.size(); ++i) {
    const std::string& key = node.key(i);
    const ConfigNode& value = node.at(key);
    const int64_t v = value.as_int();
    // Bounds, so that nothing wraps: threads and max_parallel are ints, and a Slurm array
    // limit of 0 would mean none.
    const int64_t most = key == "threads"        ? 1024
                         : key == "max_parallel" ? 100000
                                                 : int64_t{1} << 40;
    const int64_t least = key == "threads" ? 1 : 0;
    if (v < least || v > most) {
      value.fail("expected an integer in " + std::to_string(least) + ".." + std::to_string(most));
    }
    if (key == "threads") {
      r.threads = static_cast<int>(v);
    } else if (key == "memory_mb") {
      r.memory_mb = v;
    } else if (key == "time_min") {
      r.time_min = v;
    } else if (key == "max_parallel") {
      r.max_parallel = static_cast<int>(v);
    } else {
      value.fail("unknown resource (expected threads, memory_mb, time_min, max_parallel)");
    }
  }
  return r;
}

fs::path manifest_path(const std::string& dir) { return fs::path(dir) / "sweep.json"; }
fs::path marker(const std::string& dir, const SweepJob& job, const char* ext) {
  return fs::path(dir) / "jobs" / (job.name + ext);
}

nlohmann::json manifest_json(const SweepSpec& spec) {
  nlohmann::json jobs = nlohmann::json::array();
  for (const SweepJob& j : spec.jobs) {
    jobs.push_back({{"index", j.index},
                    {"name", j.name},
                    {"overrides", j.overrides},
                    {"labels", j.labels},
                    {"config_hash", j.config_hash}});
  }
  const SweepResources& r = spec.resources;
  return {{"sweep_file", spec.file},
          {"name", spec.name},
          {"experiment", spec.experiment},
          {"resources",
           {{"threads", r.threads},
            {"memory_mb", r.memory_mb},
            {"time_min", r.time_min},
            {"max_parallel", r.max_parallel}}},
          {"jobs", jobs}};
}

// The job's config as training sees it (validated), and the hash of its resolved YAML: what the
// manifest records and what a job checks again before it runs.
Config resolved_job_config(const std::string& experiment, const SweepJob& job,
                           const Registry& registry, std::string* hash,
                           const ValidationOptions& validation = {}) {
  Config config = Config::load(experiment, job.overrides);
  validate_experiment(config, registry, validation);
  *hash = config_hash(config);
  return config;
}

// Whether another process holds the job's lock (flock: released when that process dies).
bool lock_held(const fs::path& lock) {
  const int fd = ::open(lock.c_str(), O_RDONLY);
  if (fd < 0) return false;
  const bool held = ::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  return held;
}

}  // namespace

SweepSpec load_sweep(const std::string& file, const Registry& registry,
                     const ValidationOptions& validation) {
  if (!fs::is_regular_file(file)) throw UserError(file + ": no such sweep file");
  std::ifstream source(file);
  std::stringstream text;
  text << source.rdbuf();
  return load_sweep_text(text.str(), file, registry, validation);
}

SweepSpec load_sweep_text(const std::string& yaml, const std::string& file,
                          const Registry& registry, const ValidationOptions& validation) {
  const Config sweep = Config::parse(yaml, file);
  const ConfigNode& root = sweep.root();
  static const std::set<std::string> known = {"experiment", "overrides", "grid",
                                              "include",    "exclude",   "resources"};
  for (const std::string& key : root.keys()) {
    if (!known.count(key)) {
      root.at(key).fail(
          "unknown key (expected experiment, overrides, grid, include, exclude, "
          "resources)");
    }
  }
  SweepSpec spec;
  spec.file = fs::absolute(file).lexically_normal().string();
  spec.name = fs::path(file).stem().string();
  spec.text = yaml;
  // Found as a config's `defaults:` entry is ("../experiments/x.yaml" beside the sweep file,
  // "experiments/x" also in the nearest configs/ folder, EFFLOW_CONFIG_PATH and efflow's own
  // configs), so that a sweep file anywhere can name an installed experiment.
  const ConfigNode& experiment = root.at("experiment");
  if (!experiment.is_scalar() || experiment.as_string().empty()) {
    experiment.fail("expected the experiment config's path or name");
  }
  spec.experiment =
      fs::absolute(find_config_file(experiment, spec.file)).lexically_normal().string();
  const auto fixed = root.find("overrides") ? read_assignments(root.at("overrides"))
                                            : std::vector<std::pair<std::string, std::string>>{};
  if (const ConfigNode* r = root.find("resources")) spec.resources = read_resources(*r);

  // The grid's product (first key slowest), minus excluded jobs, plus included ones.
  std::vector<std::vector<std::pair<std::string, std::string>>> labelled;
  if (const ConfigNode* g = root.find("grid")) {
    const Grid grid = read_grid(*g);
    // The product is counted before it is expanded: every job is resolved and validated (about
    // a millisecond each), so a grid of a million jobs would run silently for many minutes.
    uint64_t product = 1;
    std::string factors;
    for (const auto& values : grid.values) {
      product = product > kMaxSweepJobs ? product : product * values.size();
      factors += (factors.empty() ? "" : " x ") + std::to_string(values.size());
    }
    if (product > kMaxSweepJobs) {
      g->fail("the grid has " +
              (product > uint64_t{1} << 40 ? "more than 2^40" : std::to_string(product)) +
              " jobs (" + factors + "), more than a sweep may have (" +
              std::to_string(kMaxSweepJobs) + "); split it into several sweeps");
    }
    std::vector<std::vector<std::pair<std::string, std::string>>> excluded;
    if (const ConfigNode* ex = root.find("exclude")) {
      if (!ex->is_list()) ex->fail("expected a list of maps of grid keys to values");
      for (size_t i = 0; i < ex->size(); ++i) {
        excluded.push_back(read_assignments((*ex)[i]));
        for (const auto& [key, value] : excluded.back()) {
          if (std::find(grid.keys.begin(), grid.keys.end(), key) == grid.keys.end()) {
            (*ex)[i].fail("'" + key + "' is not a key of the grid");
          }
        }
      }
    }
    std::vector<bool> exclude_used(excluded.size(), false);
    std::vector<size_t> at(grid.keys.size(), 0);
    for (bool more = true; more;) {
      std::vector<std::pair<std::string, std::string>> job;
      for (size_t k = 0; k < grid.keys.size(); ++k)
        job.emplace_back(grid.keys[k], grid.values[k][at[k]]);
      const bool drop = std::any_of(excluded.begin(), excluded.end(), [&](const auto& rule) {
        return std::all_of(rule.begin(), rule.end(), [&](const auto& kv) {
          return std::find(job.begin(), job.end(), kv) != job.end();
        });
      });
      for (size_t r = 0; r < excluded.size(); ++r) {
        if (std::all_of(excluded[r].begin(), excluded[r].end(), [&](const auto& kv) {
              return std::find(job.begin(), job.end(), kv) != job.end();
            })) {
          exclude_used[r] = true;
        }
      }
      if (!drop) labelled.push_back(std::move(job));
      more = false;
      for (size_t k = grid.keys.size(); k-- > 0;) {
        if (++at[k] < grid.values[k].size()) {
          more = true;
          break;
        }
        at[k] = 0;
      }
    }
    for (size_t r = 0; r < excluded.size(); ++r) {
      if (!exclude_used[r]) root.at("exclude")[r].fail("matches no job of the grid");
    }
  } else if (root.find("exclude")) {
    root.at("exclude").fail("exclude needs a grid");
  }
  if (const ConfigNode* in = root.find("include")) {
    if (!in->is_list()) in->fail("expected a list of maps of config keys to values");
    for (size_t i = 0; i < in->size(); ++i) {
      labelled.push_back(read_assignments((*in)[i]));
      for (size_t j = 0; j + 1 < labelled.size(); ++j) {
        if (labelled[j] == labelled.back()) (*in)[i].fail("repeats a job of the grid");
      }
    }
  }
  if (labelled.empty()) root.fail("the sweep has no jobs (give a grid or include)");
  if (labelled.size() > kMaxSweepJobs) {
    root.at("include").fail("the sweep has " + std::to_string(labelled.size()) +
                            " jobs with its include list, more than a sweep may have (" +
                            std::to_string(kMaxSweepJobs) + "); split it into several sweeps");
  }

  for (size_t i = 0; i < labelled.size(); ++i) {
    SweepJob job;
    job.index = static_cast<int>(i);
    job.name = job_name(job.index, labelled[i]);
    job.labels = labelled[i];
    for (const auto& [key, value] : fixed) job.overrides.push_back(key + "=" + value);
    for (const auto& [key, value] : labelled[i]) job.overrides.push_back(key + "=" + value);
    try {
      resolved_job_config(spec.experiment, job, registry, &job.config_hash, validation);
    } catch (const UserError& e) {
      throw UserError(spec.file + ": job " + job.name + ": " + e.what());
    }
    spec.jobs.push_back(std::move(job));
  }
  return spec;
}

namespace {

// "a,b,[1, 2],{x: 1}" -> "a", "b", "[1, 2]", "{x: 1}": commas inside brackets, braces or quotes
// belong to a value.
std::vector<std::string> split_values(const std::string& text) {
  std::vector<std::string> values(1);
  int depth = 0;
  char quote = 0;
  for (char c : text) {
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '[' || c == '{') {
      ++depth;
    } else if (c == ']' || c == '}') {
      --depth;
    } else if (c == ',' && depth == 0) {
      values.emplace_back();
      continue;
    }
    values.back() += c;
  }
  return values;
}

}  // namespace

std::string grid_sweep_yaml(const std::string& experiment, const std::vector<std::string>& axes) {
  if (axes.empty()) throw UserError("--grid: expected KEY=V1,V2,... (e.g. train.seed=0,1)");
  // Nested as in a sweep file (train.seed -> train: {seed: [...]}), each key once, in order.
  ConfigNode grid = ConfigNode::map();
  for (const std::string& axis : axes) {
    const size_t equals = axis.find('=');
    const std::string key = axis.substr(0, equals);
    if (equals == std::string::npos || equals == 0 || equals + 1 == axis.size()) {
      throw UserError("--grid: '" + axis + "': expected KEY=V1,V2,... (e.g. train.seed=0,1)");
    }
    ConfigNode* node = &grid;
    std::vector<std::string> parts;
    std::stringstream stream(key);
    for (std::string part; std::getline(stream, part, '.');) parts.push_back(part);
    if (key.back() == '.') parts.push_back("");
    for (size_t i = 0; i < parts.size(); ++i) {
      if (parts[i].empty()) throw UserError("--grid: '" + axis + "': empty part in '" + key + "'");
      ConfigNode* child = node->mutable_find(parts[i]);
      if (i + 1 == parts.size()) {
        if (child != nullptr) throw UserError("--grid: '" + key + "' is given twice");
        break;
      }
      if (child == nullptr) child = &node->set(parts[i], ConfigNode::map());
      if (!child->is_map()) {
        throw UserError("--grid: '" + key + "': " + child->path() + " is already a grid key");
      }
      node = child;
    }
    // The values as YAML, read as a sweep file's list is: `0,1` are ints, `[16, 32]` a list.
    std::string list = "[";
    for (const std::string& v : split_values(axis.substr(equals + 1))) {
      if (v.empty()) throw UserError("--grid: '" + axis + "': an empty value");
      list += (list.size() > 1 ? ", " : "") + v;
    }
    const Config values = Config::parse("values: " + list + "]", "--grid '" + axis + "'");
    node->set(parts.back(), values.at("values"));
  }
  ConfigNode root = ConfigNode::map();
  root.set("experiment",
           ConfigNode::from_string(fs::absolute(experiment).lexically_normal().string()));
  root.set("grid", grid);
  return "# efflow sweep --grid: the grid of the command line over one experiment\n" +
         config_node_to_yaml(root);
}

bool is_sweep_dir(const std::string& dir) { return fs::is_regular_file(manifest_path(dir)); }

SweepSpec read_sweep_dir(const std::string& dir) {
  const fs::path path = manifest_path(dir);
  std::ifstream f(path);
  if (!f) throw UserError(dir + ": not a sweep directory (no sweep.json)");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(f);
    SweepSpec spec;
    spec.file = j.at("sweep_file").get<std::string>();
    spec.name = j.at("name").get<std::string>();
    spec.experiment = j.at("experiment").get<std::string>();
    const auto& r = j.at("resources");
    // Range-checked before they are narrowed, so that nothing wraps (4294967297 threads is not 1).
    auto resource = [&](const char* key, int64_t most) {
      const int64_t v = r.at(key).get<int64_t>();
      if (v < 0 || v > most) {
        throw UserError(path.string() + ": resources." + key + ": expected 0.." +
                        std::to_string(most) + ", got " + std::to_string(v));
      }
      return v;
    };
    spec.resources.threads = static_cast<int>(resource("threads", 1024));
    spec.resources.memory_mb = resource("memory_mb", int64_t{1} << 40);
    spec.resources.time_min = resource("time_min", int64_t{1} << 40);
    spec.resources.max_parallel = static_cast<int>(resource("max_parallel", 100000));
    std::set<std::string> names;
    for (const auto& job : j.at("jobs")) {
      SweepJob s;
      const int64_t index = job.at("index").get<int64_t>();
      s.name = job.at("name").get<std::string>();
      s.overrides = job.at("overrides").get<std::vector<std::string>>();
      s.labels = job.at("labels").get<std::vector<std::pair<std::string, std::string>>>();
      s.config_hash = job.at("config_hash").get<std::string>();
      // The manifest is untrusted (README invites copying archived sweeps): a job's name becomes
      // a folder that a fresh start removes, so it must be one plain name inside the sweep.
      const std::string where = path.string() + ": job " + std::to_string(spec.jobs.size());
      if (index != static_cast<int64_t>(spec.jobs.size())) {
        throw UserError(where + ": index " + std::to_string(index) + ", expected " +
                        std::to_string(spec.jobs.size()) + " (jobs are numbered in order)");
      }
      s.index = static_cast<int>(index);
      if (const std::string problem = path_component_problem(ParamValue(s.name));
          !problem.empty()) {
        throw UserError(where + ": name '" + s.name + "': expected " + problem);
      }
      if (!names.insert(s.name).second) {
        throw UserError(where + ": name '" + s.name + "' is another job's too");
      }
      spec.jobs.push_back(std::move(s));
    }
    return spec;
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path.string() + ": not a sweep manifest (" + e.what() + ")");
  }
}

namespace {

// An exclusive flock on DIR/.sweep.lock for as long as it lives: two drivers adding jobs to one
// sweep at once take turns, so neither's jobs are lost from sweep.json.
class ManifestLock {
 public:
  explicit ManifestLock(const std::string& dir) {
    const fs::path path = fs::path(dir) / ".sweep.lock";
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw UserError(path.string() + ": cannot create: " + std::strerror(errno));
    while (::flock(fd_, LOCK_EX) != 0) {
      if (errno != EINTR) {
        ::close(fd_);
        throw UserError(path.string() + ": cannot lock: " + std::strerror(errno));
      }
    }
  }
  ~ManifestLock() { ::close(fd_); }
  ManifestLock(const ManifestLock&) = delete;
  ManifestLock& operator=(const ManifestLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace

SweepSpec prepare_sweep_dir(const SweepSpec& spec, const std::string& dir,
                            std::vector<std::string>* added) {
  SweepSpec result = spec;
  std::error_code ec;
  // A folder that is not this sweep's is never written into (--out pointing at a project).
  auto refuse_foreign = [&] {
    if (fs::exists(manifest_path(dir), ec)) return;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      const std::string name = entry.path().filename().string();
      if (name != ".sweep.lock") {
        throw UserError(dir +
                        ": not empty and not a sweep directory (no sweep.json); give an "
                        "empty or new folder as --out");
      }
    }
  };
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) throw UserError(dir + ": not a folder; give another --out");
    // With .sweep.lock, another driver may be making it a sweep right now (runs/ exists, its
    // sweep.json not yet): looked at under the lock, once that driver is done.
    if (!fs::exists(fs::path(dir) / ".sweep.lock", ec)) refuse_foreign();
  }
  fs::create_directories(dir, ec);
  if (ec) throw UserError(dir + ": cannot create the sweep directory: " + ec.message());
  const ManifestLock lock(dir);
  refuse_foreign();
  if (fs::exists(manifest_path(dir))) {
    const SweepSpec old = read_sweep_dir(dir);
    result.jobs = old.jobs;
    std::vector<bool> matched(spec.jobs.size(), false);
    for (const SweepJob& o : old.jobs) {
      auto it = std::find_if(spec.jobs.begin(), spec.jobs.end(),
                             [&](const SweepJob& n) { return n.overrides == o.overrides; });
      if (it == spec.jobs.end()) {
        throw UserError(spec.file + ": job " + o.name + " of " + dir +
                        " is no longer in the sweep (its grid changed); give another --out");
      }
      if (it->config_hash != o.config_hash) {
        throw UserError(spec.file + ": job " + o.name + " of " + dir +
                        " now resolves to another config (the experiment or a file it uses "
                        "changed); give another --out");
      }
      matched[it - spec.jobs.begin()] = true;
    }
    for (size_t i = 0; i < spec.jobs.size(); ++i) {
      if (matched[i]) continue;
      SweepJob job = spec.jobs[i];
      job.index = static_cast<int>(result.jobs.size());
      job.name = job_name(job.index, job.labels);
      if (added) added->push_back(job.name);
      result.jobs.push_back(std::move(job));
    }
  }
  for (const char* sub : {"runs", "jobs", "logs"}) {
    fs::create_directories(fs::path(dir) / sub, ec);
    if (ec) throw UserError(dir + ": cannot create the sweep directory: " + ec.message());
  }
  std::string text = spec.text;
  if (text.empty()) {  // a spec made in code, not read from YAML
    std::ifstream source(spec.file);
    std::stringstream file_text;
    file_text << source.rdbuf();
    text = file_text.str();
  }
  write_file_atomically(fs::path(dir) / "sweep.yaml", text);
  write_file_atomically(manifest_path(dir), manifest_json(result).dump(2) + "\n");
  return result;
}

const char* job_state_name(JobState state) {
  switch (state) {
    case JobState::kPending:
      return "pending";
    case JobState::kRunning:
      return "running";
    case JobState::kDone:
      return "done";
    case JobState::kFailed:
      return "failed";
    case JobState::kStopped:
      return "stopped";
  }
  return "?";
}

JobState job_state(const std::string& dir, const SweepJob& job) {
  if (fs::exists(marker(dir, job, ".done"))) return JobState::kDone;
  if (lock_held(marker(dir, job, ".lock"))) return JobState::kRunning;
  if (fs::exists(marker(dir, job, ".failed"))) return JobState::kFailed;
  if (fs::exists(run_checkpoint_path(job_run_dir(dir, job), "latest"))) return JobState::kStopped;
  return JobState::kPending;
}

std::string job_run_dir(const std::string& dir, const SweepJob& job) {
  return (fs::path(dir) / "runs" / job.name).string();
}

std::string job_log_path(const std::string& dir, const SweepJob& job) {
  return (fs::path(dir) / "logs" / (job.name + ".log")).string();
}

std::string job_last_log_line(const std::string& dir, const SweepJob& job) {
  std::ifstream f(job_log_path(dir, job));
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::string last, line;
  for (char c : text) {
    if (c == '\n' || c == '\r') {
      if (!line.empty()) last = line;
      line.clear();
    } else {
      line += c;
    }
  }
  return line.empty() ? last : line;
}

int reset_failed_jobs(const std::string& dir, const SweepSpec& spec) {
  int n = 0;
  for (const SweepJob& job : spec.jobs) {
    if (job_state(dir, job) == JobState::kFailed) {
      fs::remove(marker(dir, job, ".failed"));
      ++n;
    }
  }
  return n;
}

const SweepJob& sweep_job_at(const SweepSpec& spec, int index) {
  if (index < 0 || index >= static_cast<int>(spec.jobs.size())) {
    throw UserError("--index: expected 0.." + std::to_string(spec.jobs.size() - 1) + ", got " +
                    std::to_string(index));
  }
  return spec.jobs[index];
}

int run_sweep_job(const std::string& dir, int index, const Registry& registry,
                  const std::atomic<bool>* stop) {
  const SweepSpec spec = read_sweep_dir(dir);
  const SweepJob& job = sweep_job_at(spec, index);
  if (fs::exists(marker(dir, job, ".done"))) {
    std::fprintf(stderr, "sweep: job %s is done already; nothing to run\n", job.name.c_str());
    return kJobDone;
  }
  const fs::path lock_path = marker(dir, job, ".lock");
  const int lock = ::open(lock_path.c_str(), O_RDWR | O_CREAT, 0644);
  if (lock < 0) throw UserError(lock_path.string() + ": cannot create the job's lock");
  if (::flock(lock, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock);
    std::fprintf(stderr, "sweep: job %s is running in another process\n", job.name.c_str());
    return kJobBusy;
  }
  fs::remove(marker(dir, job, ".failed"));
  int code = kJobDone;
  try {
    std::string hash;
    const Config config = resolved_job_config(spec.experiment, job, registry, &hash);
    if (hash != job.config_hash) {
      throw UserError("job " + job.name + " now resolves to another config than when the sweep " +
                      "was made (" + spec.experiment + " or a file it uses changed)");
    }
    const std::string run_dir = job_run_dir(dir, job);
    TrainOptions options;
    options.stop = stop;
    options.resume = fs::exists(run_config_path(run_dir));
    // A run directory without config.yaml holds nothing a resume could use.
    if (!options.resume) fs::remove_all(run_dir);
    const auto start = std::chrono::steady_clock::now();
    const TrainOutcome outcome = train_experiment(config, registry, run_dir, options);
    if (outcome.interrupted) {
      code = kJobInterrupted;
    } else {
      if (is_toy_experiment(config, registry)) {
        evaluate_toy_run(run_dir, registry, toy_eval_options(run_dir));
      }
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      write_file_atomically(
          marker(dir, job, ".done"),
          nlohmann::json({{"seconds", seconds}, {"steps", outcome.steps}}).dump() + "\n");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "efflow: error: %s\n", e.what());
    write_file_atomically(marker(dir, job, ".failed"), std::string(e.what()) + "\n");
    code = kJobFailed;
  }
  ::close(lock);
  return code;
}

int run_sweep_local(const std::string& dir, const LocalSweepOptions& options,
                    const std::atomic<bool>* stop) {
  const SweepSpec spec = read_sweep_dir(dir);
  std::vector<const SweepJob*> queue;
  int done = 0;
  for (const SweepJob& job : spec.jobs) {
    const JobState state = job_state(dir, job);
    if (state == JobState::kDone) ++done;
    if (state == JobState::kPending || state == JobState::kStopped) queue.push_back(&job);
  }
  const int total = static_cast<int>(spec.jobs.size());
  const int workers = std::max(1, options.jobs);
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  int threads = options.threads;
  if (threads < 1) {
    threads = std::max(1, cores / workers);
    if (spec.resources.threads > 0) threads = std::min(threads, spec.resources.threads);
  }
  std::fprintf(stderr, "sweep %s: %d jobs, %d done, %zu to run on %d workers x %d threads\n",
               spec.name.c_str(), total, done, queue.size(), workers, threads);
  std::map<pid_t, std::pair<const SweepJob*, std::chrono::steady_clock::time_point>> running;
  size_t next = 0;
  bool forwarded = false;
  while (next < queue.size() || !running.empty()) {
    const bool stopping = stop && stop->load();
    while (!stopping && next < queue.size() && static_cast<int>(running.size()) < workers) {
      const SweepJob* job = queue[next++];
      const std::string index = std::to_string(job->index), t = std::to_string(threads);
      const pid_t pid = ::fork();
      if (pid < 0) throw UserError("sweep: cannot start a worker process");
      if (pid == 0) {
        const char* argv[] = {options.efflow.c_str(),
                              "--threads",
                              t.c_str(),
                              "sweep",
                              "run-job",
                              dir.c_str(),
                              "--index",
                              index.c_str(),
                              "--log",
                              nullptr};
        ::execv(options.efflow.c_str(), const_cast<char* const*>(argv));
        std::_Exit(127);
      }
      running[pid] = {job, std::chrono::steady_clock::now()};
    }
    if (stopping && !forwarded) {
      // Ctrl-C reaches the workers from the terminal too; a SIGTERM to this process does not.
      for (const auto& [pid, job] : running) ::kill(pid, SIGTERM);
      forwarded = true;
    }
    if (running.empty()) break;
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;  // a signal: look at `stop` again
      throw UserError(std::string("sweep: waitpid: ") + std::strerror(errno));
    }
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const SweepJob& job = *it->second.first;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - it->second.second).count();
    running.erase(it);
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    if (code == kJobDone) {
      ++done;
      std::fprintf(stderr, "[%d/%d] done %s (%.0f s)\n", done, total, job.name.c_str(), seconds);
    } else if (code == kJobInterrupted) {
      std::fprintf(stderr, "stopped %s (resumable)\n", job.name.c_str());
    } else if (code == kJobBusy) {
      std::fprintf(stderr, "skipped %s: running in another process\n", job.name.c_str());
    } else {
      if (!WIFEXITED(status)) {
        write_file_atomically(marker(dir, job, ".failed"),
                              "killed by signal " + std::to_string(WTERMSIG(status)) + "\n");
      }
      std::fprintf(stderr, "failed %s: %s (log: %s)\n", job.name.c_str(),
                   job_last_log_line(dir, job).c_str(), job_log_path(dir, job).c_str());
    }
  }
  return total - done;
}

SlurmArray write_slurm_array(const std::string& dir, const std::string& efflow) {
  const SweepSpec spec = read_sweep_dir(dir);
  SlurmArray array;
  for (const SweepJob& job : spec.jobs) {
    const JobState state = job_state(dir, job);
    if (state == JobState::kPending || state == JobState::kStopped) {
      array.indices.push_back(job.index);
    }
  }
  if (array.indices.empty()) return array;
  std::string list;
  for (int i : array.indices) {
    if (!list.empty()) list += ',';
    list += std::to_string(i);
  }
  if (spec.resources.max_parallel > 0) {
    list += '%';
    list += std::to_string(spec.resources.max_parallel);
  }
  const std::string abs_dir = fs::absolute(dir).lexically_normal().string();
  const int threads = std::max(1, spec.resources.threads);
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# Written by efflow sweep --backend slurm: one array task per pending job of " << abs_dir
    << ".\n"
    << "#SBATCH --job-name=efflow-" << spec.name << "\n"
    << "#SBATCH --array=" << list << "\n"
    << "#SBATCH --cpus-per-task=" << threads << "\n";
  if (spec.resources.memory_mb > 0) s << "#SBATCH --mem=" << spec.resources.memory_mb << "M\n";
  if (spec.resources.time_min > 0) s << "#SBATCH --time=" << spec.resources.time_min << "\n";
  s << "#SBATCH --output=" << abs_dir << "/logs/slurm_%A_%a.log\n"
    << "# SIGTERM to the job 120 s before its time limit: it checkpoints and requeues itself.\n"
    << "#SBATCH --signal=B:TERM@120\n"
    << "#SBATCH --requeue\n"
    << "#SBATCH --open-mode=append\n"
    << "exec " << fs::absolute(efflow).string() << " --threads " << threads << " sweep run-job "
    << abs_dir << " --index \"$SLURM_ARRAY_TASK_ID\" --log --requeue\n";
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "slurm", ec);
  array.script = (fs::path(abs_dir) / "slurm" / "array.sh").string();
  write_file_atomically(array.script, s.str());
  fs::permissions(array.script, fs::perms::owner_exec, fs::perm_options::add);
  return array;
}

}  // namespace efflow
