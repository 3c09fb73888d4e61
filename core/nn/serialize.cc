#include "efflow/nn/serialize.h"

#include <set>
#include <vector>

#include "efflow/nn/adamw.h"
#include "efflow/nn/ema.h"
#include "efflow/tensor/autograd.h"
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

}  // namespace efflow::nn
