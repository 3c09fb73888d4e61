#include "efflow/nn/serialize.h"

#include <hdf5.h>

#include <cstdio>
#include <filesystem>
#include <set>
#include <string_view>
#include <vector>

#include "efflow/nn/adamw.h"
#include "efflow/nn/ema.h"
#include "efflow/tensor/atomic_file.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/checksum.h"
#include "efflow/tensor/child_process.h"
#include "efflow/tensor/tensor_impl.h"

namespace efflow::nn {
namespace {

std::string normalize_path(const std::string& path) {
  size_t start = 0;
  while (start < path.size() && path[start] == '/') ++start;
  return path.substr(start);
}

std::string join(const std::string& group, const std::string& name) {
  const std::string g = normalize_path(group);
  return g.empty() ? name : g + "/" + name;
}

// Silences HDF5's own error printing while efflow reports errors itself.
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// Closes an HDF5 handle at scope exit.
class Handle {
 public:
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~Handle() {
    if (id_ >= 0) close_(id_);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

[[noreturn]] void fail(const std::string& file, const std::string& what) {
  throw UserError(file + ": " + what);
}

// Opens group `path` (creating it and its parents when `create`).
hid_t open_group(hid_t file, const std::string& path, bool create) {
  if (path.empty()) return H5Gopen2(file, "/", H5P_DEFAULT);
  if (H5Lexists(file, path.c_str(), H5P_DEFAULT) > 0)
    return H5Gopen2(file, path.c_str(), H5P_DEFAULT);
  if (!create) return -1;
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  return H5Gcreate2(file, path.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT);
}

// Each dataset carries the FNV-1a of its values (their float32 or float64 bytes in memory),
// checked when it is read: a flipped bit in the weights is refused, not evaluated.
// Files written before the checksum was stored have none and load as before.
constexpr const char* kChecksumAttribute = "efflow_fnv1a64";

uint64_t tensor_checksum(const Tensor& tensor) {
  const size_t bytes = static_cast<size_t>(tensor.numel()) *
                       (tensor.dtype() == DType::kFloat32 ? sizeof(float) : sizeof(double));
  return tensor.dtype() == DType::kFloat32 ? fnv1a64(tensor.data<float>(), bytes)
                                           : fnv1a64(tensor.data<double>(), bytes);
}

void write_tensor(hid_t file, const std::string& file_name, const std::string& path,
                  const Tensor& tensor) {
  std::vector<hsize_t> dims(tensor.shape().begin(), tensor.shape().end());
  Handle space(dims.empty() ? H5Screate(H5S_SCALAR)
                            : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
               H5Sclose);
  const bool is_float = tensor.dtype() == DType::kFloat32;
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  Handle dataset(H5Dcreate2(file, path.c_str(), is_float ? H5T_IEEE_F32LE : H5T_IEEE_F64LE,
                            space.get(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                 H5Dclose);
  if (!dataset.ok()) fail(file_name, "cannot create dataset '/" + path + "'");
  herr_t status = is_float ? H5Dwrite(dataset.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL,
                                      H5P_DEFAULT, tensor.data<float>())
                           : H5Dwrite(dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL,
                                      H5P_DEFAULT, tensor.data<double>());
  if (status < 0) fail(file_name, "cannot write dataset '/" + path + "'");
  const uint64_t checksum = tensor_checksum(tensor);
  Handle scalar(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attr(H5Acreate2(dataset.get(), kChecksumAttribute, H5T_STD_U64LE, scalar.get(),
                         H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  if (!attr.ok() || H5Awrite(attr.get(), H5T_NATIVE_UINT64, &checksum) < 0) {
    fail(file_name, "cannot write the checksum of dataset '/" + path + "'");
  }
}

void write_attribute(hid_t file, const std::string& file_name, const std::string& key,
                     const Archive::Attribute& value) {
  const size_t slash = key.rfind('/');
  const std::string group = slash == std::string::npos ? "" : key.substr(0, slash);
  const std::string name = slash == std::string::npos ? key : key.substr(slash + 1);
  Handle object(open_group(file, group, true), H5Gclose);
  if (!object.ok()) fail(file_name, "cannot create group '/" + group + "'");
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  herr_t status = -1;
  if (const auto* i = std::get_if<int64_t>(&value)) {
    Handle attr(H5Acreate2(object.get(), name.c_str(), H5T_STD_I64LE, space.get(), H5P_DEFAULT,
                           H5P_DEFAULT),
                H5Aclose);
    status = attr.ok() ? H5Awrite(attr.get(), H5T_NATIVE_INT64, i) : -1;
  } else if (const auto* d = std::get_if<double>(&value)) {
    Handle attr(H5Acreate2(object.get(), name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT,
                           H5P_DEFAULT),
                H5Aclose);
    status = attr.ok() ? H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, d) : -1;
  } else {
    // Variable-length UTF-8, which h5py returns as str.
    Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), H5T_VARIABLE);
    H5Tset_cset(type.get(), H5T_CSET_UTF8);
    Handle attr(
        H5Acreate2(object.get(), name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
        H5Aclose);
    const char* text = std::get<std::string>(value).c_str();
    status = attr.ok() ? H5Awrite(attr.get(), type.get(), &text) : -1;
  }
  if (status < 0) fail(file_name, "cannot write attribute '" + key + "'");
}

struct LoadState {
  Archive* archive;
  std::map<std::string, Tensor>* tensors;
  std::map<std::string, Archive::Attribute>* attributes;
  std::string file;
  std::string error;  // the first problem, naming the HDF5 object; iteration stops there
};

// Every HDF5 call of the reader is checked: a value that cannot be read is an error naming the
// object, never skipped, so that a damaged file does not load as one with a tensor or
// attribute missing (or, worse, one left at whatever the model had).
herr_t visit_attribute(hid_t location, const char* name, const H5A_info_t*, void* data) {
  auto& state = *static_cast<std::pair<LoadState*, std::string>*>(data);
  LoadState& s = *state.first;
  if (std::string_view(name) == kChecksumAttribute) return 0;  // read with its dataset
  const std::string key = state.second.empty() ? name : state.second + "/" + name;
  const auto refuse = [&](const std::string& why) {
    s.error = "cannot read attribute '" + key + "'" + why;
    return -1;
  };
  Handle attr(H5Aopen(location, name, H5P_DEFAULT), H5Aclose);
  if (!attr.ok()) return refuse("");
  Handle space(H5Aget_space(attr.get()), H5Sclose);
  Handle type(H5Aget_type(attr.get()), H5Tclose);
  if (!space.ok() || !type.ok()) return refuse("");
  if (H5Sget_simple_extent_npoints(space.get()) != 1) return 0;  // arrays: not read
  switch (H5Tget_class(type.get())) {
    case H5T_INTEGER: {
      int64_t v = 0;
      if (H5Aread(attr.get(), H5T_NATIVE_INT64, &v) < 0) return refuse("");
      (*s.attributes)[key] = v;
      break;
    }
    case H5T_FLOAT: {
      double v = 0;
      if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &v) < 0) return refuse("");
      (*s.attributes)[key] = v;
      break;
    }
    case H5T_STRING: {
      const htri_t variable = H5Tis_variable_str(type.get());
      if (variable < 0) return refuse("");
      if (variable > 0) {
        Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
        H5Tset_size(mem.get(), H5T_VARIABLE);
        H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
        char* text = nullptr;
        if (H5Aread(attr.get(), mem.get(), &text) < 0) return refuse("");
        (*s.attributes)[key] = std::string(text ? text : "");
        if (text) H5free_memory(text);
      } else {
        std::string text(H5Tget_size(type.get()), '\0');
        if (H5Aread(attr.get(), type.get(), text.data()) < 0) return refuse("");
        (*s.attributes)[key] = std::string(text.c_str());
      }
      break;
    }
    default:
      break;  // references, compounds, ...: not efflow's; ignored like arrays
  }
  return 0;
}

bool read_attributes(hid_t object, const std::string& group, LoadState& state) {
  std::pair<LoadState*, std::string> data(&state, group);
  hsize_t index = 0;
  if (H5Aiterate2(object, H5_INDEX_NAME, H5_ITER_INC, &index, visit_attribute, &data) < 0) {
    if (state.error.empty()) state.error = "cannot list the attributes of '/" + group + "'";
    return false;
  }
  return true;
}

// The most values one tensor may hold (8 GiB as float32): far above any policy here, and a
// damaged or hostile extent fails with the dataset's name instead of exhausting memory.
constexpr hsize_t kMaxTensorValues = hsize_t{1} << 31;

herr_t visit_link(hid_t root, const char* name, const H5L_info_t* info, void* data) {
  LoadState& s = *static_cast<LoadState*>(data);
  // Soft and external links are not efflow's: the objects they lead to are not read, so a
  // parameter behind one is reported missing by read_module.
  if (info->type != H5L_TYPE_HARD) return 0;
  const std::string path = name;
  const auto refuse = [&](const std::string& why) {
    s.error = why;
    return -1;
  };
  Handle object(H5Oopen(root, name, H5P_DEFAULT), H5Oclose);
  if (!object.ok()) return refuse("cannot open '/" + path + "'");
  const H5I_type_t kind = H5Iget_type(object.get());
  if (kind == H5I_GROUP) return read_attributes(object.get(), path, s) ? 0 : -1;
  if (kind != H5I_DATASET) return 0;
  if (!read_attributes(object.get(), path, s)) return -1;
  Handle type(H5Dget_type(object.get()), H5Tclose);
  if (!type.ok()) return refuse("cannot read the type of dataset '/" + path + "'");
  const H5T_class_t type_class = H5Tget_class(type.get());
  if (type_class != H5T_FLOAT && type_class != H5T_INTEGER) return 0;  // strings etc.: skipped
  const DType dtype =
      type_class == H5T_FLOAT && H5Tget_size(type.get()) == 4 ? DType::kFloat32 : DType::kFloat64;
  Handle space(H5Dget_space(object.get()), H5Sclose);
  if (!space.ok()) return refuse("cannot read the shape of dataset '/" + path + "'");
  if (H5Sget_simple_extent_type(space.get()) == H5S_NULL)
    return refuse("dataset '/" + path + "' holds no values (an empty dataspace)");
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0 || rank > kMaxDims) {
    return refuse("dataset '/" + path + "' has " + std::to_string(rank) + " dimensions (at most " +
                  std::to_string(kMaxDims) + " supported)");
  }
  std::vector<hsize_t> dims(rank);
  if (H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0)
    return refuse("cannot read the shape of dataset '/" + path + "'");
  hsize_t values = 1;
  for (hsize_t d : dims) {
    if (d != 0 && values > kMaxTensorValues / d)
      return refuse("dataset '/" + path + "' is too large to be a tensor of this program");
    values *= d;
  }
  if (values > kMaxTensorValues)
    return refuse("dataset '/" + path + "' is too large to be a tensor of this program");
  Tensor tensor = Tensor::empty(Shape(dims.begin(), dims.end()), dtype);
  const herr_t status = dtype == DType::kFloat32
                            ? H5Dread(object.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                      tensor.data<float>())
                            : H5Dread(object.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL,
                                      H5P_DEFAULT, tensor.data<double>());
  if (status < 0) return refuse("cannot read dataset '/" + path + "' (damaged data?)");
  const htri_t has_checksum = H5Aexists(object.get(), kChecksumAttribute);
  if (has_checksum < 0) return refuse("cannot read the attributes of dataset '/" + path + "'");
  if (has_checksum > 0) {
    uint64_t stored = 0;
    Handle attr(H5Aopen(object.get(), kChecksumAttribute, H5P_DEFAULT), H5Aclose);
    if (!attr.ok() || H5Aread(attr.get(), H5T_NATIVE_UINT64, &stored) < 0)
      return refuse("cannot read the checksum of dataset '/" + path + "'");
    // Only the dtype the values were written in has the stored bytes (integer datasets are
    // not efflow's and carry none).
    const bool as_written = type_class == H5T_FLOAT;
    if (as_written && tensor_checksum(tensor) != stored) {
      return refuse("dataset '/" + path +
                    "' does not match its checksum: the file is damaged (a changed byte)");
    }
  }
  (*s.tensors)[path] = tensor;
  return 0;
}

const char* attribute_type_name(const Archive::Attribute& a) {
  return std::holds_alternative<int64_t>(a)  ? "integer"
         : std::holds_alternative<double>(a) ? "float"
                                             : "string";
}

std::string describe_source(const Archive& archive) {
  return archive.source().empty() ? "archive" : archive.source();
}

}  // namespace

// ----------------------------------------------------------------- Archive
void Archive::put(const std::string& path, const Tensor& tensor) {
  EFFLOW_CHECK(tensor.defined()) << "Archive::put: '" << path << "' is undefined";
  const std::string key = normalize_path(path);
  EFFLOW_CHECK(!key.empty() && key.back() != '/') << "Archive::put: bad path '" << path << "'";
  tensors_[key] = tensor;
}

bool Archive::contains(const std::string& path) const {
  return tensors_.count(normalize_path(path)) > 0;
}

const Tensor& Archive::get(const std::string& path) const {
  auto it = tensors_.find(normalize_path(path));
  if (it == tensors_.end())
    throw UserError(describe_source(*this) + ": no dataset '/" + normalize_path(path) + "'");
  return it->second;
}

std::vector<std::string> Archive::names_in(const std::string& group) const {
  const std::string g = normalize_path(group);
  const std::string prefix = g.empty() ? "" : g + "/";
  std::vector<std::string> names;
  for (auto it = tensors_.lower_bound(prefix); it != tensors_.end(); ++it) {
    if (it->first.compare(0, prefix.size(), prefix) != 0) break;
    const std::string rest = it->first.substr(prefix.size());
    if (rest.find('/') == std::string::npos) names.push_back(rest);
  }
  return names;
}

void Archive::set_attribute(const std::string& key, Attribute value) {
  attributes_[normalize_path(key)] = std::move(value);
}

bool Archive::has_attribute(const std::string& key) const {
  return attributes_.count(normalize_path(key)) > 0;
}

void Archive::erase_attribute(const std::string& key) { attributes_.erase(normalize_path(key)); }

namespace {
const Archive::Attribute& find_attribute(const std::map<std::string, Archive::Attribute>& map,
                                         const Archive& archive, const std::string& key) {
  auto it = map.find(normalize_path(key));
  if (it == map.end())
    throw UserError(describe_source(archive) + ": no attribute '" + normalize_path(key) + "'");
  return it->second;
}
[[noreturn]] void wrong_attribute_type(const Archive& archive, const std::string& key,
                                       const Archive::Attribute& a, const char* expected) {
  throw UserError(describe_source(archive) + ": attribute '" + key + "' is a " +
                  attribute_type_name(a) + ", expected " + expected);
}
}  // namespace

int64_t Archive::int_attribute(const std::string& key) const {
  const Attribute& a = find_attribute(attributes_, *this, key);
  if (const auto* i = std::get_if<int64_t>(&a)) return *i;
  wrong_attribute_type(*this, key, a, "an integer");
}

double Archive::double_attribute(const std::string& key) const {
  const Attribute& a = find_attribute(attributes_, *this, key);
  if (const auto* d = std::get_if<double>(&a)) return *d;
  if (const auto* i = std::get_if<int64_t>(&a)) return static_cast<double>(*i);
  wrong_attribute_type(*this, key, a, "a number");
}

std::string Archive::string_attribute(const std::string& key) const {
  const Attribute& a = find_attribute(attributes_, *this, key);
  if (const auto* s = std::get_if<std::string>(&a)) return *s;
  wrong_attribute_type(*this, key, a, "a string");
}

void Archive::save(const std::string& file) const {
  namespace fs = std::filesystem;
  QuietHdf5 quiet;
  const fs::path target(file);
  const fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
  if (!fs::is_directory(folder)) fail(file, "folder '" + folder.string() + "' does not exist");
  // The file is built in memory (HDF5's core driver, no backing store) and written out by
  // write_file_atomically, whose every write is checked: HDF5 1.10 writing to a full disk
  // itself crashes or leaves a damaged file under the final name.
  std::vector<char> image;
  {
    Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    if (!fapl.ok() || H5Pset_fapl_core(fapl.get(), 1 << 20, 0) < 0) {
      fail(file, "cannot set up the in-memory file");
    }
    Handle h5(H5Fcreate("efflow-checkpoint-in-memory", H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()),
              H5Fclose);
    if (!h5.ok()) fail(file, "cannot create the in-memory file");
    for (const auto& [path, tensor] : tensors_) write_tensor(h5.get(), file, path, tensor);
    for (const auto& [key, value] : attributes_) write_attribute(h5.get(), file, key, value);
    if (H5Fflush(h5.get(), H5F_SCOPE_GLOBAL) < 0) fail(file, "cannot flush");
    const ssize_t size = H5Fget_file_image(h5.get(), nullptr, 0);
    if (size <= 0) fail(file, "cannot take the in-memory file's image");
    image.resize(static_cast<size_t>(size));
    if (H5Fget_file_image(h5.get(), image.data(), image.size()) != size) {
      fail(file, "cannot take the in-memory file's image");
    }
  }
  write_file_atomically(file, std::string_view(image.data(), image.size()));
}

Archive Archive::load(const std::string& file) {
  run_in_child_process([&] { (void)load_in_this_process(file); }, reading_options(file));
  return load_in_this_process(file);
}

Archive Archive::load_in_this_process(const std::string& file) {
  QuietHdf5 quiet;
  if (!std::filesystem::is_regular_file(file)) fail(file, "no such file");
  if (H5Fis_hdf5(file.c_str()) <= 0) fail(file, "not an HDF5 file");
  Handle h5(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!h5.ok()) fail(file, "cannot open HDF5 file");
  Archive archive;
  archive.source_ = file;
  LoadState state{&archive, &archive.tensors_, &archive.attributes_, file, ""};
  {
    Handle root(H5Gopen2(h5.get(), "/", H5P_DEFAULT), H5Gclose);
    if (!root.ok()) fail(file, "cannot open the root group '/'");
    if (!read_attributes(root.get(), "", state)) fail(file, state.error);
  }
  if (H5Lvisit(h5.get(), H5_INDEX_NAME, H5_ITER_INC, visit_link, &state) < 0)
    fail(file, state.error.empty() ? "cannot read the file's contents" : state.error);
  return archive;
}

// ----------------------------------------------------------------- modules
void write_module(Archive& archive, const std::string& group, const Module& module) {
  for (auto& [name, p] : module.named_parameters()) archive.put(join(group, "params/" + name), p);
  for (auto& [name, b] : module.named_buffers()) archive.put(join(group, "buffers/" + name), b);
}

namespace {
// Checks `expected` (name -> tensor of the model) against the archive's datasets in `group`;
// returns the problems found.
void compare(const Archive& archive, const std::string& group, const NamedTensors& expected,
             const std::string& owner, const char* kind, std::vector<std::string>& problems) {
  std::set<std::string> wanted;
  for (const auto& [name, tensor] : expected) {
    wanted.insert(name);
    const std::string path = join(group, name);
    if (!archive.contains(path)) {
      problems.push_back(std::string(kind) + " '" + name + "' " + shape_string(tensor.shape()) +
                         " of " + owner + " is missing (no dataset '/" + path + "')");
      continue;
    }
    const Tensor& stored = archive.get(path);
    if (stored.shape() != tensor.shape())
      problems.push_back(std::string(kind) + " '" + name + "' has shape " +
                         shape_string(stored.shape()) + " in the file but " +
                         shape_string(tensor.shape()) + " in " + owner);
  }
  for (const std::string& name : archive.names_in(group))
    if (!wanted.count(name))
      problems.push_back("'/" + join(group, name) + "' " +
                         shape_string(archive.get(join(group, name)).shape()) + " is not a " +
                         kind + " of " + owner);
}

[[noreturn]] void report(const Archive& archive, const std::vector<std::string>& problems) {
  // A checkpoint of another network differs everywhere: a few problems say which, the count
  // says how much (keeps the error one readable line).
  std::string message =
      describe_source(archive) + ": cannot load (" + std::to_string(problems.size()) +
      (problems.size() == 1 ? " problem" : " problems") + "; is it from another config?): ";
  const size_t shown = std::min<size_t>(problems.size(), 2);
  for (size_t i = 0; i < shown; ++i) message += (i ? "; " : "") + problems[i];
  if (problems.size() > shown)
    message += "; and " + std::to_string(problems.size() - shown) + " more";
  throw UserError(message);
}

void copy_into(Tensor& dst, const Tensor& src) {
  dst.copy_(src.dtype() == dst.dtype() ? src : src.to(dst.dtype()));
}
}  // namespace

void read_module(const Archive& archive, const std::string& group, Module& module) {
  const NamedTensors params = module.named_parameters(), buffers = module.named_buffers();
  std::vector<std::string> problems;
  compare(archive, join(group, "params"), params, module.type_name(), "parameter", problems);
  compare(archive, join(group, "buffers"), buffers, module.type_name(), "buffer", problems);
  if (!problems.empty()) report(archive, problems);
  NoGradGuard no_grad;
  for (auto [name, p] : params) copy_into(p, archive.get(join(group, "params/" + name)));
  for (auto [name, b] : buffers) copy_into(b, archive.get(join(group, "buffers/" + name)));
}

void write_optimizer(Archive& archive, const std::string& group, const AdamW& optimizer) {
  const AdamWOptions& o = optimizer.options();
  archive.set_attribute(join(group, "lr"), o.lr);
  archive.set_attribute(join(group, "beta1"), o.beta1);
  archive.set_attribute(join(group, "beta2"), o.beta2);
  archive.set_attribute(join(group, "eps"), o.eps);
  archive.set_attribute(join(group, "weight_decay"), o.weight_decay);
  for (const auto& s : optimizer.state()) {
    archive.put(join(group, "exp_avg/" + s.name), s.exp_avg);
    archive.put(join(group, "exp_avg_sq/" + s.name), s.exp_avg_sq);
    archive.put(join(group, "step/" + s.name),
                Tensor::scalar(static_cast<double>(s.step), DType::kFloat64));
  }
}

void read_optimizer(const Archive& archive, const std::string& group, AdamW& optimizer) {
  NamedTensors moments, steps;
  for (const auto& s : optimizer.state()) {
    moments.emplace_back(s.name, s.param);
    steps.emplace_back(s.name, Tensor::scalar(0.0, DType::kFloat64));
  }
  std::vector<std::string> problems;
  compare(archive, join(group, "exp_avg"), moments, "AdamW", "state", problems);
  compare(archive, join(group, "exp_avg_sq"), moments, "AdamW", "state", problems);
  compare(archive, join(group, "step"), steps, "AdamW", "step", problems);
  if (!problems.empty()) report(archive, problems);
  NoGradGuard no_grad;
  for (auto& s : optimizer.mutable_state()) {
    s.exp_avg = archive.get(join(group, "exp_avg/" + s.name)).to(s.param.dtype()).clone();
    s.exp_avg_sq = archive.get(join(group, "exp_avg_sq/" + s.name)).to(s.param.dtype()).clone();
    s.step = static_cast<int64_t>(archive.get(join(group, "step/" + s.name)).item());
  }
  if (archive.has_attribute(join(group, "lr")))
    optimizer.set_lr(archive.double_attribute(join(group, "lr")));
}

void write_ema(Archive& archive, const std::string& group, const EmaModel& ema) {
  write_module(archive, group, *ema.averaged_ptr());
  archive.set_attribute(join(group, "optimization_step"), ema.optimization_step());
}

void read_ema(const Archive& archive, const std::string& group, EmaModel& ema) {
  read_module(archive, group, ema.averaged());
  ema.set_optimization_step(archive.int_attribute(join(group, "optimization_step")));
}

void save_module(const Module& module, const std::string& file) {
  Archive archive;
  write_module(archive, "", module);
  archive.set_attribute("module", module.type_name());
  archive.save(file);
}

void load_module(Module& module, const std::string& file) {
  read_module(Archive::load(file), "", module);
}

}  // namespace efflow::nn
