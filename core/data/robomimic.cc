#include "efflow/data/robomimic.h"

#include <H5Cpp.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "efflow/tensor/error.h"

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

int demo_index(const std::string& name) {
  if (name.rfind("demo_", 0) != 0) return -1;
  try {
    return std::stoi(name.substr(5));
  } catch (...) {
    return -1;
  }
}

}  // namespace

struct RobomimicWriter::Impl {
  std::string path;
  std::string env_args;
  // Held by pointer: HDF5 1.10's C++ classes have deprecated implicit copy assignment.
  std::unique_ptr<H5::H5File> file;
  std::unique_ptr<H5::Group> data;
  std::vector<std::string> names;
};

RobomimicWriter::RobomimicWriter(const std::string& path, const std::string& env_args_json)
    : impl_(std::make_unique<Impl>()) {
  quiet_hdf5();
  impl_->path = path;
  impl_->env_args = env_args_json;
  try {
    impl_->file = std::make_unique<H5::H5File>(path, H5F_ACC_TRUNC);
    impl_->data = std::make_unique<H5::Group>(impl_->file->createGroup("data"));
  } catch (const H5::Exception& e) {
    throw UserError("cannot create dataset file '" + path + "' (is the folder writable?)");
  }
}

RobomimicWriter::~RobomimicWriter() {
  try {
    if (impl_ && impl_->file && impl_->file->getId() > 0) impl_->file->close();
  } catch (...) {
  }
}

void RobomimicWriter::add_demo(const Demo& demo) {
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
    impl_->file->close();
  } catch (const H5::Exception& e) {
    throw UserError("finishing '" + impl_->path + "' failed: " + e.getDetailMsg());
  }
}

struct RobomimicReader::Impl {
  H5::H5File file;
};

RobomimicReader::RobomimicReader(const std::string& path)
    : impl_(std::make_unique<Impl>()), path_(path) {
  quiet_hdf5();
  try {
    impl_->file.openFile(path, H5F_ACC_RDONLY);
  } catch (const H5::Exception&) {
    throw UserError("cannot open dataset '" + path + "' (missing or not an HDF5 file)");
  }
  auto need = [&](bool ok, const std::string& what) {
    if (!ok) throw UserError("'" + path + "' is not a robomimic dataset: missing " + what);
  };
  need(impl_->file.nameExists("data"), "group 'data'");
  H5::Group data = impl_->file.openGroup("data");
  need(data.attrExists("env_args"), "attribute 'data.env_args'");
  need(data.attrExists("total"), "attribute 'data.total'");
  need(impl_->file.nameExists("mask"), "group 'mask'");
  for (const std::string& demo : demo_names()) {
    H5::Group g = data.openGroup(demo);
    need(g.attrExists("num_samples"), "attribute 'data/" + demo + ".num_samples'");
    for (const char* ds : {"actions", "states", "rewards", "dones", "obs", "next_obs"})
      need(g.nameExists(ds), "'data/" + demo + "/" + ds + "'");
  }
}

RobomimicReader::~RobomimicReader() = default;

std::string RobomimicReader::env_args_json() const {
  H5::Attribute attr = impl_->file.openGroup("data").openAttribute("env_args");
  H5::StrType type = attr.getStrType();
  std::string value;
  attr.read(type, value);
  return value;
}

int64_t RobomimicReader::total() const {
  int64_t v = 0;
  impl_->file.openGroup("data").openAttribute("total").read(H5::PredType::NATIVE_INT64, &v);
  return v;
}

std::vector<std::string> RobomimicReader::demo_names() const {
  H5::Group data = impl_->file.openGroup("data");
  std::vector<std::string> names;
  for (hsize_t i = 0; i < data.getNumObjs(); ++i) {
    std::string n = data.getObjnameByIdx(i);
    if (demo_index(n) >= 0) names.push_back(n);
  }
  std::sort(names.begin(), names.end(), [](const std::string& a, const std::string& b) {
    return demo_index(a) < demo_index(b);
  });
  return names;
}

std::vector<std::string> RobomimicReader::mask(const std::string& name) const {
  H5::Group mask = impl_->file.openGroup("mask");
  if (!mask.nameExists(name)) throw UserError("'" + path_ + "' has no dataset 'mask/" + name + "'");
  H5::DataSet ds = mask.openDataSet(name);
  H5::StrType type = ds.getStrType();
  const size_t width = type.getSize();
  hsize_t n = 0;
  ds.getSpace().getSimpleExtentDims(&n);
  std::vector<char> buffer(n * width + 1, '\0');
  if (n > 0) ds.read(buffer.data(), type);
  std::vector<std::string> out;
  for (hsize_t i = 0; i < n; ++i) {
    std::string s(buffer.data() + i * width, width);
    s.erase(std::find(s.begin(), s.end(), '\0'), s.end());
    out.push_back(s);
  }
  return out;
}

int64_t RobomimicReader::num_samples(const std::string& demo) const {
  int64_t v = 0;
  impl_->file.openGroup("data")
      .openGroup(demo)
      .openAttribute("num_samples")
      .read(H5::PredType::NATIVE_INT64, &v);
  return v;
}

bool RobomimicReader::has(const std::string& demo, const std::string& dataset) const {
  H5::Group data = impl_->file.openGroup("data");
  if (!data.nameExists(demo)) return false;
  H5::Group g = data.openGroup(demo);
  const auto slash = dataset.find('/');
  if (slash == std::string::npos) return g.nameExists(dataset);
  return g.nameExists(dataset.substr(0, slash)) &&
         g.openGroup(dataset.substr(0, slash)).nameExists(dataset.substr(slash + 1));
}

Array RobomimicReader::read(const std::string& demo, const std::string& dataset) const {
  if (!has(demo, dataset))
    throw UserError("'" + path_ + "' has no dataset 'data/" + demo + "/" + dataset + "'");
  H5::DataSet ds = impl_->file.openDataSet("data/" + demo + "/" + dataset);
  H5::DataSpace space = ds.getSpace();
  const int rank = space.getSimpleExtentNdims();
  std::vector<hsize_t> dims(rank);
  space.getSimpleExtentDims(dims.data());
  Array out;
  size_t count = 1;
  for (hsize_t d : dims) {
    out.shape.push_back(static_cast<int64_t>(d));
    count *= d;
  }
  if (count == 0) return out;
  const H5T_class_t cls = ds.getTypeClass();
  if (cls == H5T_INTEGER && ds.getIntType().getSize() == 1) {
    out.bytes.resize(count);
    ds.read(out.bytes.data(), H5::PredType::NATIVE_UINT8);
  } else if (cls == H5T_INTEGER || cls == H5T_FLOAT) {
    out.values.resize(count);
    ds.read(out.values.data(), H5::PredType::NATIVE_DOUBLE);
  } else {
    throw UserError("'" + path_ + "': dataset 'data/" + demo + "/" + dataset + "' is not numeric");
  }
  return out;
}

std::vector<std::string> RobomimicReader::obs_keys(const std::string& demo) const {
  H5::Group g = impl_->file.openGroup("data/" + demo + "/obs");
  std::vector<std::string> keys;
  for (hsize_t i = 0; i < g.getNumObjs(); ++i) keys.push_back(g.getObjnameByIdx(i));
  return keys;
}

}  // namespace efflow::data
