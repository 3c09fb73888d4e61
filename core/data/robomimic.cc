#include "efflow/data/robomimic.h"

#include <H5Cpp.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <numeric>
#include <vector>

#include "efflow/base/atomic_file.h"
#include "efflow/base/child_process.h"
#include "efflow/base/error.h"

namespace efflow::data {

int64_t Array::row_size() const {
  int64_t n = 1;
  for (size_t i = 1; i < shape.size(); ++i) n *= shape[i];
  return n;
}

namespace {

void quiet_hdf5() {
  static const bool once = [] {
    H5::Exception::dontPrint();
    return true;
  }();
  (void)once;
}

void write_string_attr(H5::H5Object& object, const std::string& name, const std::string& value) {
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  type.setCset(H5T_CSET_UTF8);
  H5::Attribute attr = object.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  attr.write(type, value);
}

void write_int_attr(H5::H5Object& object, const std::string& name, int64_t value) {
  H5::Attribute attr =
      object.createAttribute(name, H5::PredType::NATIVE_INT64, H5::DataSpace(H5S_SCALAR));
  attr.write(H5::PredType::NATIVE_INT64, &value);
}

template <class T>
void write_dataset(H5::Group& group, const std::string& name, const std::vector<hsize_t>& dims,
                   const T* data, const H5::PredType& file_type, const H5::PredType& mem_type,
                   bool compress) {
  H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
  H5::DSetCreatPropList props;
  if (compress && dims[0] > 0) {
    std::vector<hsize_t> chunk = dims;
    chunk[0] = std::min<hsize_t>(dims[0], 16);
    props.setChunk(static_cast<int>(chunk.size()), chunk.data());
    props.setDeflate(4);
  }
  H5::DataSet ds = group.createDataSet(name, file_type, space, props);
  if (dims[0] > 0) ds.write(data, mem_type);
}

void write_rows(H5::Group& group, const std::string& name,
                const std::vector<std::vector<double>>& rows) {
  const hsize_t cols = rows.empty() ? 0 : rows[0].size();
  std::vector<double> flat;
  flat.reserve(rows.size() * cols);
  for (const auto& r : rows) {
    EFFLOW_CHECK(r.size() == cols) << name << ": ragged rows";
    flat.insert(flat.end(), r.begin(), r.end());
  }
  write_dataset(group, name, {rows.size(), cols}, flat.data(), H5::PredType::IEEE_F64LE,
                H5::PredType::NATIVE_DOUBLE, false);
}

void write_obs(H5::Group& parent, const std::string& name,
               const std::vector<ObservationDict>& steps) {
  H5::Group g = parent.createGroup(name);
  if (steps.empty()) return;
  for (const auto& [key, first] : steps[0]) {
    std::vector<hsize_t> dims{steps.size()};
    for (int64_t d : first.shape) dims.push_back(static_cast<hsize_t>(d));
    if (first.is_image()) {
      std::vector<uint8_t> flat;
      flat.reserve(steps.size() * first.u8.size());
      for (const ObservationDict& s : steps) {
        const ObservationArray& a = s.at(key);
        EFFLOW_CHECK(a.u8.size() == first.u8.size()) << key << ": size changed within a demo";
        flat.insert(flat.end(), a.u8.begin(), a.u8.end());
      }
      write_dataset(g, key, dims, flat.data(), H5::PredType::STD_U8LE, H5::PredType::NATIVE_UINT8,
                    true);
    } else {
      std::vector<float> flat;
      flat.reserve(steps.size() * first.f32.size());
      for (const ObservationDict& s : steps) {
        const ObservationArray& a = s.at(key);
        EFFLOW_CHECK(a.f32.size() == first.f32.size()) << key << ": size changed within a demo";
        flat.insert(flat.end(), a.f32.begin(), a.f32.end());
      }
      write_dataset(g, key, dims, flat.data(), H5::PredType::IEEE_F32LE, H5::PredType::NATIVE_FLOAT,
                    false);
    }
  }
}

void write_names(H5::Group& group, const std::string& name, const std::vector<std::string>& names) {
  size_t width = 1;
  for (const auto& n : names) width = std::max(width, n.size());
  std::vector<char> buffer(names.size() * width, '\0');
  for (size_t i = 0; i < names.size(); ++i)
    std::copy(names[i].begin(), names[i].end(), buffer.begin() + i * width);
  H5::StrType type(H5::PredType::C_S1, width);
  type.setStrpad(H5T_STR_NULLPAD);
  const hsize_t dims[1] = {names.size()};
  H5::DataSpace space(1, dims);
  H5::DataSet ds = group.createDataSet(name, type, space);
  if (!names.empty()) ds.write(buffer.data(), type);
}

}  // namespace

struct RobomimicWriter::Impl {
  std::string path;
  std::string env_args;
  // Held by pointer: HDF5 1.10's C++ classes have deprecated implicit copy assignment.
  std::unique_ptr<H5::H5File> file;
  std::unique_ptr<H5::Group> data;
  std::vector<std::string> names;
  bool finished = false;

  // Drops the in-memory file (a writer that did not finish).
  void discard() noexcept {
    try {
      data.reset();
      if (file && file->getId() > 0) file->close();
    } catch (...) {
    }
  }
};

RobomimicWriter::RobomimicWriter(const std::string& path, const std::string& env_args_json)
    : impl_(std::make_unique<Impl>()) {
  namespace fs = std::filesystem;
  quiet_hdf5();
  impl_->path = path;
  impl_->env_args = env_args_json;
  const fs::path target(path);
  const fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
  if (!fs::is_directory(folder))
    throw UserError("cannot create dataset file '" + path + "': folder '" + folder.string() +
                    "' does not exist");
  if (fs::is_directory(target))
    throw UserError("cannot create dataset file '" + path + "': it is a folder");
  // In memory (HDF5's core driver, no backing store) until finish(), which writes the file's
  // image with write_file_atomically: HDF5 1.10 writing to a full disk itself crashes or leaves
  // a damaged file, and an existing dataset must never be replaced by one.
  try {
    H5::FileAccPropList access;
    access.setCore(size_t{4} << 20, false);
    impl_->file = std::make_unique<H5::H5File>("efflow-dataset-in-memory", H5F_ACC_TRUNC,
                                               H5::FileCreatPropList::DEFAULT, access);
    impl_->data = std::make_unique<H5::Group>(impl_->file->createGroup("data"));
  } catch (const H5::Exception&) {
    impl_->discard();
    throw UserError("cannot create dataset file '" + path + "' (out of memory?)");
  }
}

RobomimicWriter::~RobomimicWriter() {
  if (impl_ && !impl_->finished) impl_->discard();
}

void RobomimicWriter::add_demo(const Demo& demo) {
  EFFLOW_CHECK(!impl_->finished) << "RobomimicWriter::add_demo after finish()";
  const std::string name = "demo_" + std::to_string(count_);
  try {
    H5::Group g = impl_->data->createGroup(name);
    write_int_attr(g, "num_samples", demo.size());
    write_int_attr(g, "episode_seed", static_cast<int64_t>(demo.episode_seed));
    write_rows(g, "actions", demo.actions);
    write_rows(g, "states", demo.states);
    write_dataset(g, "rewards", {demo.rewards.size()}, demo.rewards.data(),
                  H5::PredType::IEEE_F64LE, H5::PredType::NATIVE_DOUBLE, false);
    write_dataset(g, "dones", {demo.dones.size()}, demo.dones.data(), H5::PredType::STD_I64LE,
                  H5::PredType::NATIVE_INT64, false);
    write_obs(g, "obs", demo.obs);
    write_obs(g, "next_obs", demo.next_obs);
  } catch (const H5::Exception& e) {
    throw UserError("writing " + name + " to '" + impl_->path + "' failed: " + e.getDetailMsg());
  }
  impl_->names.push_back(name);
  ++count_;
  total_ += demo.size();
}

void RobomimicWriter::finish(double valid_fraction) {
  EFFLOW_CHECK(!impl_->finished) << "RobomimicWriter::finish twice";
  const int n = count_;
  int n_valid = static_cast<int>(std::lround(valid_fraction * n));
  if (n >= 2) n_valid = std::clamp(n_valid, 1, n - 1);
  std::vector<std::string> train, valid;
  // Evenly spread validation demos (every k-th), deterministic.
  for (int i = 0; i < n; ++i) {
    const bool is_valid = n_valid > 0 && (i * n_valid) / n != ((i + 1) * n_valid) / n;
    (is_valid ? valid : train).push_back(impl_->names[i]);
  }
  try {
    write_int_attr(*impl_->data, "total", total_);
    write_string_attr(*impl_->data, "env_args", impl_->env_args);
    H5::Group mask = impl_->file->createGroup("mask");
    write_names(mask, "train", train);
    write_names(mask, "valid", valid);
    impl_->data.reset();
    impl_->file->flush(H5F_SCOPE_GLOBAL);
  } catch (const H5::Exception& e) {
    throw UserError("finishing '" + impl_->path + "' failed: " + e.getDetailMsg());
  }
  const hid_t id = impl_->file->getId();
  const ssize_t size = H5Fget_file_image(id, nullptr, 0);
  std::vector<char> image(size > 0 ? static_cast<size_t>(size) : 0);
  if (size <= 0 || H5Fget_file_image(id, image.data(), image.size()) != size) {
    throw UserError("finishing '" + impl_->path + "' failed: cannot take the file's image");
  }
  impl_->file->close();
  write_file_atomically(impl_->path, std::string_view(image.data(), image.size()));
  impl_->finished = true;
}

// --- Reading -------------------------------------------------------------------------------
// The reader takes files as robomimic and h5py write them, not only RobomimicWriter's: it
// checks only what it is asked to read, when it is asked, so that a file without next_obs,
// rewards or env_args still serves training on actions and obs.

namespace {

// The number of a demo group, or -1 when `name` is not demo_<digits> (data may hold other
// groups, and "demo_1a" must not pass for demo 1).
int64_t demo_index(const std::string& name) {
  constexpr size_t kPrefix = 5;  // "demo_"
  if (name.size() <= kPrefix || name.size() > kPrefix + 18 || name.rfind("demo_", 0) != 0)
    return -1;
  int64_t v = 0;
  for (size_t i = kPrefix; i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9') return -1;
    v = v * 10 + (name[i] - '0');
  }
  return v;
}

// "a, b, c", cut after `limit` items so that one line stays readable for 1000-demo files.
std::string join_some(const std::vector<std::string>& items, size_t limit = 16) {
  if (items.empty()) return "nothing";
  std::string out;
  for (size_t i = 0; i < items.size() && i < limit; ++i) out += (i ? ", " : "") + items[i];
  if (items.size() > limit) out += ", ... (" + std::to_string(items.size()) + " in all)";
  return out;
}

// What a link of a group leads to. Hostile or damaged files hold links that lead nowhere (a
// soft link to a removed object, an external link to a missing file); HDF5 only finds out when
// the link is followed, so the reader looks before it opens anything and can say which link it
// is instead of failing somewhere in HDF5.
struct Target {
  bool exists = false;                 // a link of that name is there
  H5O_type_t type = H5O_TYPE_UNKNOWN;  // of the object it leads to, when that can be reached
  std::string broken;                  // why it cannot be reached, e.g. "is a soft link to ..."
};

Target inspect(const H5::Group& group, const std::string& name) {
  Target t;
  const hid_t id = group.getId();
  // The C API here: it reports with return codes, where the C++ API throws for "not there".
  if (name.empty() || H5Lexists(id, name.c_str(), H5P_DEFAULT) <= 0) return t;
  t.exists = true;
  H5L_info_t info;
  if (H5Lget_info(id, name.c_str(), &info, H5P_DEFAULT) < 0) {
    t.broken = "is a link HDF5 cannot read";
    return t;
  }
  if (info.type == H5L_TYPE_SOFT || info.type == H5L_TYPE_EXTERNAL) {
    std::vector<char> value(info.u.val_size + 1, '\0');
    if (H5Lget_val(id, name.c_str(), value.data(), value.size(), H5P_DEFAULT) < 0) {
      t.broken = "is a link HDF5 cannot read";
      return t;
    }
    // A soft link to nothing is "not there" to H5Oexists_by_name; an external link to a
    // missing file is an error there: either way nothing can be opened.
    if (H5Oexists_by_name(id, name.c_str(), H5P_DEFAULT) <= 0) {
      if (info.type == H5L_TYPE_SOFT) {
        t.broken = "is a soft link to '" + std::string(value.data()) + "', which does not exist";
      } else {
        unsigned flags = 0;
        const char* file = nullptr;
        const char* object = nullptr;
        if (H5Lunpack_elink_val(value.data(), info.u.val_size, &flags, &file, &object) < 0)
          t.broken = "is an external link HDF5 cannot read";
        else
          t.broken = "is an external link to '" + std::string(object) + "' in file '" +
                     std::string(file) + "', which cannot be opened (a missing file or object)";
      }
      return t;
    }
  } else if (info.type != H5L_TYPE_HARD) {
    t.broken = "is a user-defined link, which efflow does not follow";
    return t;
  }
  try {
    t.type = group.childObjType(name);
  } catch (const H5::Exception& e) {
    t.broken = "cannot be opened (HDF5: " + e.getDetailMsg() + ")";
  }
  return t;
}

const char* type_name(H5O_type_t type) {
  switch (type) {
    case H5O_TYPE_GROUP:
      return "a group";
    case H5O_TYPE_DATASET:
      return "a dataset";
    case H5O_TYPE_NAMED_DATATYPE:
      return "a named datatype";
    default:
      return "an object of an unknown kind";
  }
}

// Whether `name` in `group` is an object of type `want`: false when nothing of that name is
// there (callers say what is missing and what is there instead); a UserError naming `where`
// (its path from the root, e.g. "data/demo_0/actions") when the link leads nowhere, or when it
// leads to something else and `other_type_is_error` (else false).
bool is_object(const H5::Group& group, const std::string& name, H5O_type_t want,
               const std::string& file, const std::string& where, bool other_type_is_error) {
  const Target t = inspect(group, name);
  if (!t.exists) return false;
  if (!t.broken.empty()) throw UserError("'" + file + "': " + where + " " + t.broken);
  if (t.type != want && !other_type_is_error) return false;
  if (t.type != want)
    throw UserError("'" + file + "': " + where + " is " + type_name(t.type) + ", expected " +
                    type_name(want));
  return true;
}

// A group's members as `prefix`name, groups marked with a trailing '/' and links that lead
// nowhere with " (broken link)", in name order.
std::vector<std::string> members(const H5::Group& group, const std::string& prefix) {
  std::vector<std::string> out;
  for (hsize_t i = 0; i < group.getNumObjs(); ++i) {
    const std::string name = group.getObjnameByIdx(i);
    const Target t = inspect(group, name);
    out.push_back(prefix + name +
                  (!t.broken.empty()          ? " (broken link)"
                   : t.type == H5O_TYPE_GROUP ? "/"
                                              : ""));
  }
  return out;
}

std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> parts;
  size_t begin = 0;
  while (begin <= path.size()) {
    const size_t end = std::min(path.find('/', begin), path.size());
    if (end > begin) parts.push_back(path.substr(begin, end - begin));
    begin = end + 1;
  }
  return parts;
}

size_t physical_memory_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  return pages > 0 && page > 0 ? static_cast<size_t>(pages) * static_cast<size_t>(page)
                               : std::numeric_limits<size_t>::max();
}

const char* class_name(H5T_class_t cls) {
  switch (cls) {
    case H5T_STRING:
      return "strings";
    case H5T_COMPOUND:
      return "compound records";
    case H5T_ENUM:
      return "enum values";
    case H5T_REFERENCE:
      return "references";
    case H5T_VLEN:
      return "variable-length sequences";
    case H5T_ARRAY:
      return "array elements";
    case H5T_OPAQUE:
      return "opaque bytes";
    case H5T_BITFIELD:
      return "bit fields";
    case H5T_INTEGER:
      return "integers";
    case H5T_FLOAT:
      return "floats";
    default:
      return "values of an unknown type";
  }
}

}  // namespace

struct RobomimicReader::Impl {
  H5::H5File file;
  std::string path;
  std::vector<std::string> demos;  // by number; read once, the file is opened read-only

  [[noreturn]] void fail(const std::string& what) const {
    throw UserError("'" + path + "': " + what);
  }

  // is_object() for this file: `where` is the path of `name` from the root.
  bool is_a(const H5::Group& group, const std::string& name, H5O_type_t want,
            const std::string& where, bool other_type_is_error = true) const {
    return is_object(group, name, want, path, where, other_type_is_error);
  }

  H5::Group data() const { return file.openGroup("data"); }

  H5::Group demo_group(const std::string& demo) const {
    H5::Group d = data();
    if (!is_a(d, demo, H5O_TYPE_GROUP, "data/" + demo))
      fail("there is no group 'data/" + demo + "' (data has: " + join_some(demos) + ")");
    return d.openGroup(demo);
  }

  // Walks `dataset` ("actions", "obs/robot0_eef_pos") down from data/<demo>. Returns the
  // deepest group reached, whether the whole path is a dataset, and what that group holds, so
  // that a missing key is reported with what is there instead. A broken link on the way is a
  // UserError; so is a group where a dataset belongs (or the other way round) when `strict`.
  struct Found {
    H5::Group group;
    std::string leaf;
    std::string prefix;  // the group's path below the demo, "" or "obs/"
    bool ok = false;
  };
  Found find(const std::string& demo, const std::string& dataset, bool strict = true) const {
    const std::vector<std::string> parts = split_path(dataset);
    // A chain, not one reassigned Group: HDF5 1.10's classes deprecate copy assignment.
    std::vector<H5::Group> chain{demo_group(demo)};
    std::string prefix;
    const std::string root = "data/" + demo + "/";
    for (size_t i = 0; i + 1 < parts.size(); ++i) {
      if (!is_a(chain.back(), parts[i], H5O_TYPE_GROUP, root + prefix + parts[i], strict))
        return {chain.back(), "", prefix};
      chain.push_back(chain.back().openGroup(parts[i]));
      prefix += parts[i] + "/";
    }
    if (parts.empty()) return {chain.back(), "", prefix};
    const bool ok =
        is_a(chain.back(), parts.back(), H5O_TYPE_DATASET, root + prefix + parts.back(), strict);
    return {chain.back(), parts.back(), prefix, ok};
  }

  H5::DataSet open(const std::string& demo, const std::string& dataset) const {
    Found f = find(demo, dataset);
    if (!f.ok)
      fail("data/" + demo + " has no dataset '" + dataset +
           "' (it has: " + join_some(members(f.group, f.prefix)) + ")");
    return f.group.openDataSet(f.leaf);
  }

  // A scalar numeric attribute; `where` names it in errors, e.g. "data/demo_0.num_samples".
  int64_t int_attr(const H5::H5Object& object, const std::string& name,
                   const std::string& where) const {
    H5::Attribute attr = object.openAttribute(name);
    const H5T_class_t cls = attr.getTypeClass();
    if ((cls != H5T_INTEGER && cls != H5T_FLOAT) || attr.getSpace().getSimpleExtentNpoints() != 1)
      fail("attribute '" + where + "' is not a single number");
    int64_t v = 0;
    if (cls == H5T_FLOAT) {
      // HDF5 turns NaN or 1e300 into some integer without a word: look at the float first.
      double d = 0;
      attr.read(H5::PredType::NATIVE_DOUBLE, &d);
      if (!std::isfinite(d) || d != std::floor(d) || std::abs(d) > 1e15)
        fail("attribute '" + where + "' is " + std::to_string(d) + ", not a whole number");
      v = static_cast<int64_t>(d);
    } else {
      attr.read(H5::PredType::NATIVE_INT64, &v);
    }
    if (v < 0) fail("attribute '" + where + "' is " + std::to_string(v) + ", not a count");
    return v;
  }

  // Every number read is finite: a NaN or inf in actions or observations would train a
  // network into NaNs or drive the simulator (and its IK) into nonsense far from where the
  // value sits. The message names the row (the demo's step) and the column.
  void check_finite(const std::string& where, const Array& array) const {
    const auto bad = std::find_if(array.values.begin(), array.values.end(),
                                  [](double v) { return !std::isfinite(v); });
    if (bad == array.values.end()) return;
    const int64_t index = bad - array.values.begin();
    const int64_t row_size = std::max<int64_t>(1, array.row_size());
    std::string at;  // nothing for a scalar
    if (array.shape.size() == 1) at = " at step " + std::to_string(index);
    if (array.shape.size() > 1)
      at = " at step " + std::to_string(index / row_size) + " (value " +
           std::to_string(index % row_size) + " of the row)";
    const std::string value = std::isnan(*bad) ? "nan" : *bad > 0 ? "inf" : "-inf";
    fail("dataset '" + where + "' holds a non-finite value (" + value + ")" + at);
  }

  // A damaged header can claim any shape or string width (found by fuzz_robomimic): `count`
  // values of `element` bytes (`overflow`: the count itself overflowed) that could never fit in
  // memory are refused, naming `what` and the `claim`, instead of failing inside the allocator.
  void check_fits_memory(const std::string& what, const std::string& claim, size_t count,
                         size_t element, bool overflow) const {
    size_t bytes = 0;
    overflow |= __builtin_mul_overflow(count, element, &bytes);
    const size_t memory = physical_memory_bytes();
    if (overflow || bytes > memory)
      fail(what + " claims " + claim + ", more than this machine's " +
           std::to_string(memory >> 20) + " MiB of memory (a damaged file?)");
  }

  // Turns HDF5's exceptions (which are not std::exceptions, so the CLI would report them as a
  // crash) into a UserError naming the file and what was being read.
  template <class F>
  auto guard(const std::string& what, F&& body) const -> decltype(body()) {
    try {
      return body();
    } catch (const H5::Exception& e) {
      fail("reading " + what + " failed: " + e.getDetailMsg());
    }
  }
};

RobomimicReader::RobomimicReader(const std::string& path)
    : impl_(std::make_unique<Impl>()), path_(path) {
  run_in_child_process([&] { RobomimicReader(path, Unchecked{}).read_everything(); },
                       reading_options(path));
  open();
}

RobomimicReader::RobomimicReader(const std::string& path, Unchecked)
    : impl_(std::make_unique<Impl>()), path_(path) {
  open();
}

void RobomimicReader::open() {
  const std::string& path = path_;
  quiet_hdf5();
  impl_->path = path;
  try {
    impl_->file.openFile(path, H5F_ACC_RDONLY);
  } catch (const H5::Exception&) {
    throw UserError("cannot open dataset '" + path + "' (missing or not an HDF5 file)");
  }
  impl_->guard("the demo list", [&] {
    const auto refuse = [&](const std::string& what) {
      throw UserError("'" + path + "' is not a robomimic dataset: " + what);
    };
    if (!impl_->is_a(impl_->file.openGroup("/"), "data", H5O_TYPE_GROUP, "data"))
      refuse("missing group 'data'");
    const H5::Group data = impl_->data();
    for (hsize_t i = 0; i < data.getNumObjs(); ++i) {
      const std::string name = data.getObjnameByIdx(i);
      if (demo_index(name) < 0) continue;  // e.g. a "mask" or "meta" group of another tool
      // Every demo is checked here, so that a broken one is named at once, not after the
      // demos before it have been trained on or replayed.
      impl_->is_a(data, name, H5O_TYPE_GROUP, "data/" + name);
      impl_->demos.push_back(name);
    }
    // HDF5 lists links by name (demo_0, demo_11, demo_2); demos go by their number. Equal
    // numbers (demo_1, demo_01) keep name order so that the order never depends on the file.
    std::sort(impl_->demos.begin(), impl_->demos.end(),
              [](const std::string& a, const std::string& b) {
                const int64_t ia = demo_index(a), ib = demo_index(b);
                return ia != ib ? ia < ib : a < b;
              });
    // An empty data group is still a dataset (no demos collected) when it says what it is.
    if (impl_->demos.empty() && !data.attrExists("env_args"))
      refuse("group 'data' has no demo_<i> groups and no attribute 'env_args'");
  });
}

RobomimicReader::~RobomimicReader() = default;

std::string RobomimicReader::env_args_json() const {
  return impl_->guard("attribute 'data.env_args'", [&] {
    const H5::Group data = impl_->data();
    if (!data.attrExists("env_args"))
      impl_->fail("group 'data' has no attribute 'env_args' (the environment's JSON description)");
    H5::Attribute attr = data.openAttribute("env_args");
    if (attr.getTypeClass() != H5T_STRING)
      impl_->fail("attribute 'data.env_args' is not a string (it holds " +
                  std::string(class_name(attr.getTypeClass())) + ")");
    // Its own string type, variable-length (h5py's str) or fixed (np.bytes_): HDF5 does not
    // convert between ASCII and UTF-8.
    std::string value;
    attr.read(attr.getStrType(), value);
    return value;
  });
}

int64_t RobomimicReader::total() const {
  return impl_->guard("attribute 'data.total'", [&] {
    const H5::Group data = impl_->data();
    if (data.attrExists("total")) return impl_->int_attr(data, "total", "data.total");
    // robomimic's total is the sum of the demos' lengths; files without it still have those.
    int64_t sum = 0;
    for (const std::string& demo : impl_->demos) sum += num_samples(demo);
    return sum;
  });
}

std::vector<std::string> RobomimicReader::demo_names() const { return impl_->demos; }

bool RobomimicReader::has_mask(const std::string& name) const {
  return impl_->guard("dataset 'mask/" + name + "'", [&] {
    const H5::Group root = impl_->file.openGroup("/");
    return impl_->is_a(root, "mask", H5O_TYPE_GROUP, "mask") &&
           impl_->is_a(root.openGroup("mask"), name, H5O_TYPE_DATASET, "mask/" + name);
  });
}

std::vector<std::string> RobomimicReader::mask(const std::string& name) const {
  return impl_->guard("dataset 'mask/" + name + "'", [&] {
    const H5::Group root = impl_->file.openGroup("/");
    if (!impl_->is_a(root, "mask", H5O_TYPE_GROUP, "mask"))
      impl_->fail("no dataset 'mask/" + name + "' (the file has no group 'mask')");
    const H5::Group group = root.openGroup("mask");
    if (!impl_->is_a(group, name, H5O_TYPE_DATASET, "mask/" + name))
      impl_->fail("no dataset 'mask/" + name + "' (mask has: " + join_some(members(group, "")) +
                  ")");
    H5::DataSet ds = group.openDataSet(name);
    if (ds.getTypeClass() != H5T_STRING)
      impl_->fail("dataset 'mask/" + name + "' holds " + class_name(ds.getTypeClass()) +
                  ", not demo names");
    const H5::DataSpace space = ds.getSpace();
    const auto n = static_cast<size_t>(space.getSimpleExtentNpoints());
    // The file's own string type as the memory type: no ASCII/UTF-8 conversion, which HDF5
    // refuses.
    const H5::StrType type = ds.getStrType();
    std::vector<std::string> out;
    if (n == 0) return out;
    const size_t width = type.isVariableStr() ? sizeof(char*) : type.getSize();
    impl_->check_fits_memory(
        "dataset 'mask/" + name + "'",
        std::to_string(n) + " names" +
            (type.isVariableStr() ? "" : " of " + std::to_string(width) + " bytes"),
        n, width, false);
    if (type.isVariableStr()) {
      // h5py's str and string_dtype(): one pointer per name, allocated by HDF5.
      std::vector<char*> names(n, nullptr);
      ds.read(names.data(), type);
      for (char* s : names) out.emplace_back(s ? s : "");
      H5::DataSet::vlenReclaim(names.data(), type, space);
    } else {
      // numpy 'S' arrays and RobomimicWriter: fixed width, padded with NULs (or spaces).
      std::vector<char> buffer(n * width, '\0');
      ds.read(buffer.data(), type);
      for (size_t i = 0; i < n; ++i) {
        std::string s(buffer.data() + i * width, width);
        s.erase(std::find(s.begin(), s.end(), '\0'), s.end());
        s.erase(s.find_last_not_of(' ') + 1);
        out.push_back(std::move(s));
      }
    }
    // A mask is a set: a demo listed three times would be trained on with three times the
    // weight of the others.
    std::vector<std::string> sorted = out;
    std::sort(sorted.begin(), sorted.end());
    if (auto at = std::adjacent_find(sorted.begin(), sorted.end()); at != sorted.end()) {
      impl_->fail("dataset 'mask/" + name + "' lists '" + *at + "' " +
                  std::to_string(std::count(out.begin(), out.end(), *at)) +
                  " times (each demo at most once)");
    }
    return out;
  });
}

int64_t RobomimicReader::num_samples(const std::string& demo) const {
  return impl_->guard("data/" + demo + ".num_samples", [&] {
    const H5::Group g = impl_->demo_group(demo);
    if (g.attrExists("num_samples"))
      return impl_->int_attr(g, "num_samples", "data/" + demo + ".num_samples");
    // robomimic sets num_samples to the number of actions; count those when it is missing.
    if (!impl_->find(demo, "actions").ok)
      impl_->fail("data/" + demo + " has no attribute 'num_samples' and no dataset 'actions'");
    const H5::DataSpace space = impl_->open(demo, "actions").getSpace();
    if (space.getSimpleExtentNdims() < 1)
      impl_->fail("data/" + demo + "/actions has no rows to count (it is a scalar)");
    std::vector<hsize_t> dims(space.getSimpleExtentNdims());
    space.getSimpleExtentDims(dims.data());
    return static_cast<int64_t>(dims[0]);
  });
}

bool RobomimicReader::has(const std::string& demo, const std::string& dataset) const {
  return impl_->guard("data/" + demo + "/" + dataset, [&] {
    if (!impl_->is_a(impl_->data(), demo, H5O_TYPE_GROUP, "data/" + demo)) return false;
    return impl_->find(demo, dataset, /*strict=*/false).ok;
  });
}

Array RobomimicReader::read(const std::string& demo, const std::string& dataset) const {
  const std::string where = "data/" + demo + "/" + dataset;
  return impl_->guard(where, [&] {
    H5::DataSet ds = impl_->open(demo, dataset);
    const H5::DataSpace space = ds.getSpace();
    Array out;
    if (space.getSimpleExtentType() == H5S_NULL) return out;
    std::vector<hsize_t> dims(space.getSimpleExtentNdims());
    space.getSimpleExtentDims(dims.data());
    size_t count = 1;
    bool overflow = false;
    for (hsize_t d : dims) {
      out.shape.push_back(static_cast<int64_t>(d));
      overflow |= __builtin_mul_overflow(count, static_cast<size_t>(d), &count);
    }
    const H5T_class_t cls = ds.getTypeClass();
    const bool integer_enum =
        cls == H5T_ENUM && ds.getEnumType().getSuper().getClass() == H5T_INTEGER;
    if (cls != H5T_INTEGER && cls != H5T_FLOAT && !integer_enum)
      impl_->fail("dataset '" + where + "' holds " + class_name(cls) + ", not numbers");
    // actions and states are (T, D) in robomimic; a (T, 7, 1) array would otherwise be read as
    // rows of 7 and pass for what it is not.
    if ((dataset == "actions" || dataset == "states") && out.shape.size() != 2)
      impl_->fail("dataset '" + where + "' has " + std::to_string(out.shape.size()) +
                  " dimensions, expected 2 (steps, values per step)");
    if (count == 0) return out;
    const bool as_bytes = cls == H5T_INTEGER && ds.getIntType().getSize() == 1 &&
                          ds.getIntType().getSign() == H5T_SGN_NONE;
    std::string shape;
    for (int64_t d : out.shape) shape += (shape.empty() ? "" : ", ") + std::to_string(d);
    impl_->check_fits_memory("dataset '" + where + "'", "shape [" + shape + "]", count,
                             as_bytes ? 1 : sizeof(double), overflow);
    if (as_bytes) {
      // uint8 (images) stays bytes; int8 would lose its sign there, so it becomes values.
      out.bytes.resize(count);
      ds.read(out.bytes.data(), H5::PredType::NATIVE_UINT8);
    } else if (integer_enum) {
      // h5py stores numpy bool as an enum {FALSE, TRUE} over int8, and HDF5 converts enums
      // only to enums: read the stored integers as they are, then convert them in place.
      const H5::EnumType type = ds.getEnumType();
      std::vector<unsigned char> buffer(count * std::max(type.getSize(), sizeof(double)));
      ds.read(buffer.data(), type);
      type.getSuper().convert(H5::PredType::NATIVE_DOUBLE, count, buffer.data(), nullptr);
      out.values.resize(count);
      std::memcpy(out.values.data(), buffer.data(), count * sizeof(double));
    } else {
      // float64 (robomimic's actions and low-dim obs), float32, any integer: as double.
      out.values.resize(count);
      ds.read(out.values.data(), H5::PredType::NATIVE_DOUBLE);
    }
    impl_->check_finite(where, out);
    return out;
  });
}

std::vector<std::string> RobomimicReader::obs_keys(const std::string& demo) const {
  return impl_->guard("data/" + demo + "/obs", [&] {
    const H5::Group g = impl_->demo_group(demo);
    if (!impl_->is_a(g, "obs", H5O_TYPE_GROUP, "data/" + demo + "/obs"))
      impl_->fail("data/" + demo + " has no group 'obs' (it has: " + join_some(members(g, "")) +
                  ")");
    const H5::Group obs = g.openGroup("obs");
    std::vector<std::string> keys;
    for (hsize_t i = 0; i < obs.getNumObjs(); ++i) {
      const std::string name = obs.getObjnameByIdx(i);
      // Groups below obs/ are not observation keys; a broken link is an error (is_a).
      const Target t = inspect(obs, name);
      if (!t.broken.empty() || t.type != H5O_TYPE_GROUP)
        if (impl_->is_a(obs, name, H5O_TYPE_DATASET, "data/" + demo + "/obs/" + name))
          keys.push_back(name);
    }
    return keys;
  });
}

namespace {
// The dataset paths below `group` as `prefix`name ("obs/robot0_eef_pos"), `depth` groups down
// at most, and no more than `budget` of them in all (hard links can make a group its own
// member; a hostile file can hold millions of links).
void dataset_paths(const H5::Group& group, const std::string& prefix, int depth, size_t& budget,
                   std::vector<std::string>& out) {
  for (hsize_t i = 0; i < group.getNumObjs() && budget > 0; ++i, --budget) {
    const std::string name = group.getObjnameByIdx(i);
    const Target t = inspect(group, name);
    if (!t.broken.empty() || t.type == H5O_TYPE_DATASET) out.push_back(prefix + name);
    if (t.broken.empty() && t.type == H5O_TYPE_GROUP && depth > 0)
      dataset_paths(group.openGroup(name), prefix + name + "/", depth - 1, budget, out);
  }
}

std::vector<std::string> sorted_unique(std::vector<std::string> names) {
  std::sort(names.begin(), names.end());
  names.erase(std::unique(names.begin(), names.end()), names.end());
  return names;
}
}  // namespace

void RobomimicReader::read_everything() const {
  const auto attempt = [](const auto& read) {
    try {
      read();
    } catch (const UserError&) {
      // refused here as it will be when a caller asks; only a crash matters to this pass
    }
  };
  attempt([&] { (void)env_args_json(); });
  attempt([&] { (void)total(); });
  std::vector<std::string> masks;
  attempt([&] {
    impl_->guard("group 'mask'", [&] {
      const H5::Group root = impl_->file.openGroup("/");
      if (!impl_->is_a(root, "mask", H5O_TYPE_GROUP, "mask")) return;
      size_t budget = 10000;
      dataset_paths(root.openGroup("mask"), "", 0, budget, masks);
    });
  });
  for (const char* usual : {"train", "valid"}) masks.push_back(usual);
  for (const std::string& name : sorted_unique(masks)) attempt([&] { (void)mask(name); });
  for (const std::string& demo : impl_->demos) {
    attempt([&] { (void)num_samples(demo); });
    std::vector<std::string> paths;
    attempt([&] {
      impl_->guard("data/" + demo, [&] {
        size_t budget = 10000;
        dataset_paths(impl_->demo_group(demo), "", 3, budget, paths);
      });
    });
    for (const char* usual : {"actions", "rewards", "dones", "states"}) paths.push_back(usual);
    std::vector<std::string> keys;
    attempt([&] { keys = obs_keys(demo); });
    for (const std::string& key : keys) paths.push_back("next_obs/" + key);
    // The usual names and next_obs of each key are asked for even when they are not listed
    // (a missing name is looked up, too); each path is read once.
    for (const std::string& path : sorted_unique(paths)) {
      attempt([&] {
        if (has(demo, path)) (void)read(demo, path);
      });
    }
  }
}

}  // namespace efflow::data
