// The plugin registry: loads plugin libraries (dlopen), indexes their components by
// (kind, name) and creates them from validated parameters.
//
// Search path, in order: the plugin folder of the tree this libefflow_policy was loaded from (the
// build tree's plugins/ folder, or <libdir>/efflow/plugins next to an installed library, so an
// install that was moved still finds its plugins), then every folder of EFFLOW_PLUGIN_PATH
// (colon-separated). Only one tree is searched because the build tree and an install of it
// hold the same plugins, and two components with the same (kind, name) are an error naming
// both files. Libraries are the files named efflow_plugin_*.so, loaded in name order.
//
// Libraries are never unloaded: objects they created may outlive any registry.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "efflow/base/params.h"
#include "efflow/registry/plugin_abi.h"

namespace efflow {

struct PluginComponent {
  std::string kind;
  std::string name;
  std::string summary;
  std::string library_path;
  std::string library_name;
  std::string library_version;
  const EfflowPluginEntry* entry = nullptr;

  // "plugin objective/fabo (library /.../efflow_plugin_objectives.so)", for messages.
  std::string label() const {
    return "plugin " + kind + "/" + name + " (library " + library_path + ")";
  }
};

class EFFLOW_EXPORT Registry {
 public:
  // The process-wide registry, with the default search path loaded on first use.
  static Registry& global();

  Registry();
  ~Registry();
  Registry(const Registry&) = delete;
  Registry& operator=(const Registry&) = delete;

  // Folders searched by load_search_path(), in order.
  static std::vector<std::string> search_path();
  // The kinds a library may register, sorted: those of efflow's interfaces (encoder, objective,
  // sampler, task, toy_task, velocity_field), those added with add_kind, and those named in
  // EFFLOW_PLUGIN_KINDS (colon-separated). Any other kind is refused at load, since a component
  // of a kind nothing asks for (a typo such as "objectve") could never be used.
  static std::vector<std::string> known_kinds();
  // For a program (or test) that defines an interface of its own; call before loading.
  static void add_kind(const std::string& kind);
  // Loads every efflow_plugin_*.so in the search path (missing folders are skipped), but for
  // libraries that link a layer of efflow this process has not loaded (a task plugin needs
  // libefflow_sim; libefflow_runtime has only base, engine and policy): those are left out and
  // named when a component is not found.
  void load_search_path();
  // The libraries load_search_path() left out, with the layers each lacks.
  struct LeftOut {
    std::string path;
    std::string missing;  // "libefflow_sim.so, ..."
  };
  const std::vector<LeftOut>& left_out() const { return left_out_; }
  // Loads one library; UserError naming the file on dlopen failure, ABI mismatch, an entry
  // point that throws, an unknown kind or a duplicate (kind, name).
  void load_library(const std::string& path);

  std::vector<PluginComponent> components() const;  // sorted by kind, then name
  bool has(const std::string& kind, const std::string& name) const;
  // UserError naming `context` and the nearest known name when (kind, name) is unknown.
  const PluginComponent& find(const std::string& kind, const std::string& name,
                              const std::string& context) const;

  // Validates `given` against the component's ParamSpecs and constructs it.
  template <class Interface>
  std::shared_ptr<Interface> create(const std::string& name,
                                    const std::map<std::string, ParamValue>& given,
                                    const std::string& context) const {
    const PluginComponent& c = find(Interface::kKind, name, context);
    Params params = Params::validated(c.entry->params, given, context);
    return std::static_pointer_cast<Interface>(instantiate(c, params, context));
  }
  template <class Interface>
  std::shared_ptr<Interface> create(const std::string& name, const Params& params,
                                    const std::string& context) const {
    const PluginComponent& c = find(Interface::kKind, name, context);
    return std::static_pointer_cast<Interface>(instantiate(c, params, context));
  }

  // Runs the component's factory; a UserError it throws gets `context` as a prefix. Any other
  // exception (a bug or an allocation failure in the plugin) and a null result become a
  // UserError naming the component and its library, as the plugin is outside efflow.
  std::shared_ptr<void> instantiate(const PluginComponent& component, const Params& params,
                                    const std::string& context) const;

 private:
  struct Library;
  std::vector<std::unique_ptr<Library>> libraries_;
  std::map<std::pair<std::string, std::string>, PluginComponent> components_;
  std::vector<LeftOut> left_out_;
};

}  // namespace efflow
