// Plugin loading (dlopen), ABI checks and the (kind, name) index.
#include "efflow/registry/registry.h"

#include <dlfcn.h>
#include <elf.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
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

// The DT_NEEDED entries of an ELF64 shared object (the libraries it was linked against), or
// nullopt when `path` is not one this reader understands (dlopen then has the last word). Every
// offset is checked against the file's size: a damaged file is "not understood", never a crash.
std::optional<std::vector<std::string>> elf_needed(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto fits = [&](uint64_t offset, uint64_t size) {
    return offset <= bytes.size() && size <= bytes.size() - offset;
  };
  auto read = [&]<class T>(uint64_t offset, T& out) {
    if (!fits(offset, sizeof(T))) return false;
    std::memcpy(&out, bytes.data() + offset, sizeof(T));
    return true;
  };
  Elf64_Ehdr header{};
  if (!read(0, header) || std::memcmp(header.e_ident, ELFMAG, SELFMAG) != 0 ||
      header.e_ident[EI_CLASS] != ELFCLASS64 || header.e_phentsize != sizeof(Elf64_Phdr)) {
    return std::nullopt;
  }
  std::vector<Elf64_Phdr> loads;
  std::optional<Elf64_Phdr> dynamic;
  for (uint16_t i = 0; i < header.e_phnum; ++i) {
    Elf64_Phdr ph{};
    if (!read(header.e_phoff + uint64_t{i} * sizeof(Elf64_Phdr), ph)) return std::nullopt;
    if (ph.p_type == PT_LOAD) loads.push_back(ph);
    if (ph.p_type == PT_DYNAMIC) dynamic = ph;
  }
  if (!dynamic) return std::vector<std::string>{};  // links nothing
  // DT_STRTAB is an address; the file offset is found through the segment that maps it.
  auto file_offset = [&](uint64_t address) -> std::optional<uint64_t> {
    for (const Elf64_Phdr& ph : loads) {
      if (address >= ph.p_vaddr && address - ph.p_vaddr < ph.p_filesz) {
        return ph.p_offset + (address - ph.p_vaddr);
      }
    }
    return std::nullopt;
  };
  std::vector<uint64_t> needed_offsets;
  std::optional<uint64_t> strtab;
  for (uint64_t at = dynamic->p_offset;
       at + sizeof(Elf64_Dyn) <= dynamic->p_offset + dynamic->p_filesz; at += sizeof(Elf64_Dyn)) {
    Elf64_Dyn entry{};
    if (!read(at, entry)) return std::nullopt;
    if (entry.d_tag == DT_NULL) break;
    if (entry.d_tag == DT_NEEDED) needed_offsets.push_back(entry.d_un.d_val);
    if (entry.d_tag == DT_STRTAB) strtab = file_offset(entry.d_un.d_ptr);
  }
  if (!strtab)
    return needed_offsets.empty() ? std::optional(std::vector<std::string>{}) : std::nullopt;
  std::vector<std::string> names;
  for (uint64_t offset : needed_offsets) {
    if (!fits(*strtab, offset)) return std::nullopt;
    const uint64_t start = *strtab + offset;
    const size_t end = bytes.find('\0', start);
    if (start >= bytes.size() || end == std::string::npos) return std::nullopt;
    names.push_back(bytes.substr(start, end - start));
  }
  return names;
}

// The layers of efflow (libefflow_<layer>.so) that the library at `path` links and this process
// has not loaded: "" for none. A program that links only some layers (a robot's controller
// linking libefflow_runtime: base, engine, policy) then leaves out the plugins of the layers it
// lacks (tasks need libefflow_sim) instead of loading the simulator and its libraries for
// nothing, or failing.
std::string missing_layers(const std::string& path) {
  const std::optional<std::vector<std::string>> needed = elf_needed(path);
  if (!needed) return "";
  std::string missing;
  for (const std::string& name : *needed) {
    if (name.rfind("libefflow_", 0) != 0) continue;
    void* loaded = dlopen(name.c_str(), RTLD_LAZY | RTLD_NOLOAD);
    if (loaded != nullptr) {
      dlclose(loaded);  // RTLD_NOLOAD still counts a reference
      continue;
    }
    missing += (missing.empty() ? "" : ", ") + name;
  }
  return missing;
}

// The folder the core libraries (libefflow_policy.so, this code's, and the other layers) were
// loaded from, or "" when it cannot be told.
std::string core_library_dir() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&canonical_or_same), &info) == 0 ||
      info.dli_fname == nullptr) {
    return "";
  }
  return canonical_or_same(fs::path(info.dli_fname).parent_path().string());
}

std::string tree_plugin_dir() {
  std::string lib_dir = core_library_dir();
  if (lib_dir.empty()) return EFFLOW_INSTALL_PLUGIN_DIR;
  if (lib_dir == canonical_or_same(EFFLOW_CORE_BUILD_LIB_DIR)) return EFFLOW_BUILD_PLUGIN_DIR;
  // Installed layout: <libdir>/libefflow_policy.so and <libdir>/efflow/plugins/.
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
    for (const std::string& file : files) {
      if (std::string missing = missing_layers(file); !missing.empty()) {
        left_out_.push_back({canonical_or_same(file), missing});
        continue;
      }
      load_library(file);
    }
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
  for (const LeftOut& library : left_out_) {
    message += "; not loaded: " + library.path + ", which needs " + library.missing +
               " (this program links fewer layers of efflow; a policy's components must link "
               "only up to the policy layer: efflow_add_plugin(... LAYER policy))";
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

}  // namespace efflow
