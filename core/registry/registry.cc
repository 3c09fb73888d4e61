// Plugin loading (dlopen), ABI checks and the (kind, name) index.
#include "efflow/registry/registry.h"

#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace efflow {

struct Registry::Library {
  std::string path;
  void* handle = nullptr;
  const EfflowPluginDescriptor* descriptor = nullptr;
};

Registry::Registry() = default;
Registry::~Registry() = default;

Registry& Registry::global() {
  static Registry* registry = [] {
    auto* r = new Registry();  // never destroyed: plugin objects may outlive static teardown
    r->load_search_path();
    return r;
  }();
  return *registry;
}

namespace {

std::string canonical_or_same(const std::string& path) {
  std::error_code error;
  fs::path canonical = fs::weakly_canonical(path, error);
  return error ? path : canonical.string();
}

// The folder libefflow_core.so was loaded from, or "" when it cannot be told.
std::string core_library_dir() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&nearest_name), &info) == 0 || info.dli_fname == nullptr) {
    return "";
  }
  return canonical_or_same(fs::path(info.dli_fname).parent_path().string());
}

std::string tree_plugin_dir() {
  std::string lib_dir = core_library_dir();
  if (lib_dir.empty()) return EFFLOW_INSTALL_PLUGIN_DIR;
  if (lib_dir == canonical_or_same(EFFLOW_CORE_BUILD_LIB_DIR)) return EFFLOW_BUILD_PLUGIN_DIR;
  // Installed layout: <libdir>/libefflow_core.so and <libdir>/efflow/plugins/.
  return (fs::path(lib_dir) / "efflow" / "plugins").string();
}

std::string library_error(const std::string& path, const std::string& what) {
  return "plugin library " + path + ": " + what;
}

std::mutex& kinds_mutex() {
  static std::mutex mutex;
  return mutex;
}
std::set<std::string>& added_kinds() {
  static std::set<std::string> kinds;
  return kinds;
}

std::string joined(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : ", ") + item;
  return out;
}

}  // namespace

std::vector<std::string> Registry::known_kinds() {
  // The kKind of each interface (policy/ and sim/ headers), spelled out because registry/ sits
  // beside sim/ and may not include it.
  std::set<std::string> kinds = {"encoder", "objective", "sampler",
                                 "task",    "toy_task",  "velocity_field"};
  {
    std::lock_guard<std::mutex> lock(kinds_mutex());
    kinds.insert(added_kinds().begin(), added_kinds().end());
  }
  if (const char* env = std::getenv("EFFLOW_PLUGIN_KINDS")) {
    std::stringstream stream(env);
    for (std::string kind; std::getline(stream, kind, ':');) {
      if (!kind.empty()) kinds.insert(kind);
    }
  }
  return {kinds.begin(), kinds.end()};
}

void Registry::add_kind(const std::string& kind) {
  EFFLOW_CHECK(!kind.empty()) << "Registry::add_kind with an empty kind";
  std::lock_guard<std::mutex> lock(kinds_mutex());
  added_kinds().insert(kind);
}

std::vector<std::string> Registry::search_path() {
  std::vector<std::string> dirs = {tree_plugin_dir()};
  if (const char* env = std::getenv("EFFLOW_PLUGIN_PATH")) {
    std::stringstream stream(env);
    std::string dir;
    while (std::getline(stream, dir, ':')) {
      if (!dir.empty()) dirs.push_back(dir);
    }
  }
  return dirs;
}

void Registry::load_search_path() {
  std::set<std::string> seen_dirs;
  for (const std::string& dir : search_path()) {
    std::error_code error;
    if (!fs::is_directory(dir, error)) continue;
    if (!seen_dirs.insert(canonical_or_same(dir)).second) continue;
    std::vector<std::string> files;
    for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
      std::string name = entry.path().filename().string();
      if (name.rfind("efflow_plugin_", 0) == 0 && entry.path().extension() == ".so") {
        files.push_back(entry.path().string());
      }
    }
    std::sort(files.begin(), files.end());
    for (const std::string& file : files) load_library(file);
  }
}

void Registry::load_library(const std::string& given_path) {
  std::error_code error;
  if (!fs::exists(given_path, error)) {
    throw UserError(library_error(given_path, "no such file"));
  }
  const std::string path = canonical_or_same(given_path);
  for (const auto& library : libraries_) {
    if (library->path == path) return;  // already loaded
  }

  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* message = dlerror();
    throw UserError(library_error(
        path, std::string("dlopen failed: ") + (message ? message : "unknown error")));
  }
  // A refused library made no objects yet, so it can be unloaded again.
  auto refuse = [&](const std::string& what) {
    dlclose(handle);
    throw UserError(library_error(path, what));
  };
  dlerror();
  void* symbol = dlsym(handle, EFFLOW_PLUGIN_ENTRY_SYMBOL);
  if (symbol == nullptr) {
    refuse(std::string("no entry point '") + EFFLOW_PLUGIN_ENTRY_SYMBOL +
           "' (not an efflow plugin, or built without EFFLOW_PLUGIN_LIBRARY)");
  }
  auto entry_point = reinterpret_cast<EfflowPluginEntryPoint>(symbol);
  const EfflowPluginDescriptor* descriptor = nullptr;
  std::optional<std::string> thrown;
  try {
    // The entry point builds the plugin's entries (its parameter lists, its factories): plugin
    // code that may throw, and what it throws is the plugin's failure, not efflow's.
    descriptor = entry_point();
  } catch (...) {
    // Refused after the handler: the exception object may need the library's code to die.
    thrown = current_exception_text();
  }
  if (thrown) {
    refuse(std::string("its entry point ") + EFFLOW_PLUGIN_ENTRY_SYMBOL + " threw: " + *thrown);
  }
  if (descriptor == nullptr) refuse("entry point returned no descriptor");
  // Version and size first: nothing else in the descriptor can be trusted before they match.
  if (descriptor->abi_version != EFFLOW_PLUGIN_ABI_VERSION) {
    refuse("plugin ABI version " + std::to_string(descriptor->abi_version) +
           ", but this efflow (" EFFLOW_VERSION_STRING ") expects " +
           std::to_string(EFFLOW_PLUGIN_ABI_VERSION) + "; rebuild the plugin against this efflow");
  }
  if (descriptor->struct_size != sizeof(EfflowPluginDescriptor)) {
    refuse("plugin descriptor size " + std::to_string(descriptor->struct_size) +
           " bytes, but this efflow expects " + std::to_string(sizeof(EfflowPluginDescriptor)) +
           "; rebuild the plugin against this efflow");
  }
  if (descriptor->entry_struct_size != sizeof(EfflowPluginEntry)) {
    refuse("plugin entry size " + std::to_string(descriptor->entry_struct_size) +
           " bytes, but this efflow expects " + std::to_string(sizeof(EfflowPluginEntry)) +
           " (built with another compiler or standard library?); rebuild the plugin");
  }
  if (descriptor->param_spec_struct_size != sizeof(ParamSpec)) {
    refuse("plugin parameter declaration (ParamSpec) size " +
           std::to_string(descriptor->param_spec_struct_size) + " bytes, but this efflow expects " +
           std::to_string(sizeof(ParamSpec)) + "; rebuild the plugin against this efflow");
  }
  if (descriptor->entry_count > 0 && descriptor->entries == nullptr) refuse("entries is null");
  const std::string library_name = descriptor->library_name ? descriptor->library_name : "";
  const std::string library_version =
      descriptor->library_version ? descriptor->library_version : "";

  // Check every entry before registering any, so a refused library leaves no trace.
  const std::vector<std::string> kinds = known_kinds();
  std::map<std::pair<std::string, std::string>, PluginComponent> added;
  for (size_t i = 0; i < descriptor->entry_count; ++i) {
    const EfflowPluginEntry& entry = descriptor->entries[i];
    const std::string id = entry.kind + "/" + entry.name;
    if (entry.kind.empty() || entry.name.empty())
      refuse("entry " + std::to_string(i) + " has an empty kind or name");
    if (!std::binary_search(kinds.begin(), kinds.end(), entry.kind)) {
      const std::string near = nearest_name(entry.kind, kinds);
      refuse(id + ": unknown plugin kind '" + entry.kind + "'" +
             (near.empty() ? "" : " (did you mean " + near + "?)") +
             "; known kinds: " + joined(kinds));
    }
    if (!entry.create) refuse(id + " has no factory");
    std::set<std::string> param_names;
    for (const ParamSpec& spec : entry.params) {
      if (!param_names.insert(spec.name).second) {
        refuse(id + " declares parameter '" + spec.name + "' twice");
      }
      if (spec.name == "type") refuse(id + " declares a parameter named 'type' (reserved)");
      if (std::string problem = param_spec_problem(spec); !problem.empty()) {
        refuse(id + " parameter '" + spec.name + "' " + problem);
      }
    }
    auto key = std::make_pair(entry.kind, entry.name);
    if (added.count(key)) refuse("defines " + id + " twice");
    auto existing = components_.find(key);
    if (existing != components_.end()) {
      dlclose(handle);
      throw UserError("duplicate plugin " + id + ": defined in " + existing->second.library_path +
                      " and in " + path);
    }
    added[key] = PluginComponent{entry.kind,   entry.name,      entry.summary, path,
                                 library_name, library_version, &entry};
  }
  auto library = std::make_unique<Library>();
  library->path = path;
  library->handle = handle;
  library->descriptor = descriptor;
  libraries_.push_back(std::move(library));
  components_.merge(added);
}

std::vector<PluginComponent> Registry::components() const {
  std::vector<PluginComponent> all;
  for (const auto& [key, component] : components_) all.push_back(component);
  return all;
}

bool Registry::has(const std::string& kind, const std::string& name) const {
  return components_.count({kind, name}) > 0;
}

const PluginComponent& Registry::find(const std::string& kind, const std::string& name,
                                      const std::string& context) const {
  auto it = components_.find({kind, name});
  if (it != components_.end()) return it->second;

  std::vector<std::string> same_kind;
  std::vector<std::string> other_kinds;
  for (const auto& [key, component] : components_) {
    if (key.first == kind) same_kind.push_back(key.second);
    if (key.first != kind && key.second == name) other_kinds.push_back(key.first);
  }
  std::string message =
      (context.empty() ? "" : context + ": ") + "unknown " + kind + " '" + name + "'";
  std::string near = nearest_name(name, same_kind);
  if (!near.empty()) message += " (did you mean " + near + "?)";
  if (same_kind.empty()) {
    message += ": no " + kind + " plugins are loaded (searched:";
    for (const std::string& dir : search_path()) message += " " + dir;
    message += "; add folders to EFFLOW_PLUGIN_PATH)";
  } else {
    message += "; known: ";
    for (size_t i = 0; i < same_kind.size(); ++i) message += (i ? ", " : "") + same_kind[i];
    message += " (a plugin of your own: add its folder to EFFLOW_PLUGIN_PATH)";
  }
  for (const std::string& other : other_kinds) {
    message += "; note: '" + name + "' is a " + other;
  }
  // A folder of EFFLOW_PLUGIN_PATH that is not there is the likeliest reason for a missing one.
  for (const std::string& dir : search_path()) {
    std::error_code error;
    if (dir != tree_plugin_dir() && !fs::is_directory(dir, error)) {
      message += "; EFFLOW_PLUGIN_PATH folder '" + dir + "' does not exist";
    }
  }
  throw UserError(message);
}

std::shared_ptr<void> Registry::instantiate(const PluginComponent& component, const Params& params,
                                            const std::string& context) const {
  const std::string prefix = context.empty() ? "" : context + ": ";
  const std::string plugin = component.label();
  std::shared_ptr<void> object;
  try {
    object = component.entry->create(params);
  } catch (const UserError& error) {
    if (context.empty()) throw;
    throw UserError(prefix + error.what());
  } catch (...) {
    throw UserError(prefix + plugin + " failed to construct: " + current_exception_text());
  }
  if (object == nullptr) throw UserError(prefix + plugin + ": its factory returned null");
  return object;
}

namespace {
// Optimal string alignment distance (Levenshtein plus swaps of neighbours, the commonest
// typo: "stpes"), case-insensitive.
size_t edit_distance(const std::string& a, const std::string& b) {
  auto same = [&](size_t i, size_t j) {
    return std::tolower(static_cast<unsigned char>(a[i])) ==
           std::tolower(static_cast<unsigned char>(b[j]));
  };
  std::vector<std::vector<size_t>> d(a.size() + 1, std::vector<size_t>(b.size() + 1));
  for (size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    for (size_t j = 1; j <= b.size(); ++j) {
      d[i][j] = std::min(
          {d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (same(i - 1, j - 1) ? 0 : 1)});
      if (i > 1 && j > 1 && same(i - 1, j - 2) && same(i - 2, j - 1)) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[a.size()][b.size()];
}
}  // namespace

std::string nearest_name(const std::string& given, const std::vector<std::string>& candidates) {
  // A third of the length, at least 1 and at most 3 edits: close enough to be a typo, far
  // enough apart not to suggest unrelated names.
  const size_t limit = std::clamp<size_t>(given.size() / 3, 1, 3);
  std::string best;
  size_t best_distance = limit + 1;
  for (const std::string& candidate : candidates) {
    size_t distance = edit_distance(given, candidate);
    if (distance < best_distance) {
      best_distance = distance;
      best = candidate;
    }
  }
  return best;
}

}  // namespace efflow
