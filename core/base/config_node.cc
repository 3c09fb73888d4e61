// ConfigNode: efflow's own tree of typed values with provenance (no YAML here: the config
// layer reads and writes YAML into and out of it, core/config/config.cc).
#include "efflow/base/config_node.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace efflow {

namespace {

std::string item_path(const std::string& path, size_t index) {
  return path + "[" + std::to_string(index) + "]";
}

}  // namespace
// ---------------------------------------------------------------------------------------------
// ConfigNode

ConfigNode ConfigNode::map() {
  ConfigNode node;
  node.kind_ = Kind::kMap;
  return node;
}
ConfigNode ConfigNode::list() {
  ConfigNode node;
  node.kind_ = Kind::kList;
  return node;
}
ConfigNode ConfigNode::from_bool(bool value) {
  ConfigNode node;
  node.kind_ = Kind::kBool;
  node.bool_ = value;
  node.text_ = value ? "true" : "false";
  return node;
}
ConfigNode ConfigNode::from_int(int64_t value) {
  ConfigNode node;
  node.kind_ = Kind::kInt;
  node.int_ = value;
  node.text_ = std::to_string(value);
  return node;
}
ConfigNode ConfigNode::from_double(double value) {
  ConfigNode node;
  node.kind_ = Kind::kDouble;
  node.double_ = value;
  node.text_ = format_double(value);
  return node;
}
ConfigNode ConfigNode::from_string(std::string value) {
  ConfigNode node;
  node.kind_ = Kind::kString;
  node.text_ = std::move(value);
  return node;
}
ConfigNode ConfigNode::from_param(const ParamValue& value) {
  switch (param_value_type(value)) {
    case ParamType::kBool:
      return from_bool(std::get<bool>(value));
    case ParamType::kInt:
      return from_int(std::get<int64_t>(value));
    case ParamType::kDouble:
      return from_double(std::get<double>(value));
    case ParamType::kString:
      return from_string(std::get<std::string>(value));
    case ParamType::kIntList: {
      ConfigNode node = list();
      for (int64_t v : std::get<std::vector<int64_t>>(value)) node.push_back(from_int(v));
      return node;
    }
    case ParamType::kDoubleList: {
      ConfigNode node = list();
      for (double v : std::get<std::vector<double>>(value)) node.push_back(from_double(v));
      return node;
    }
    case ParamType::kStringList: {
      ConfigNode node = list();
      for (const auto& v : std::get<std::vector<std::string>>(value)) {
        node.push_back(from_string(v));
      }
      return node;
    }
  }
  return ConfigNode();
}

const char* ConfigNode::kind_name(Kind kind) {
  switch (kind) {
    case Kind::kNull:
      return "null";
    case Kind::kBool:
      return "bool";
    case Kind::kInt:
      return "int";
    case Kind::kDouble:
      return "double";
    case Kind::kString:
      return "string";
    case Kind::kList:
      return "list";
    case Kind::kMap:
      return "map";
  }
  return "?";
}

std::string ConfigNode::describe() const {
  switch (kind_) {
    case Kind::kNull:
      return "null";
    case Kind::kList:
      return "a list";
    case Kind::kMap:
      return "a map";
    case Kind::kString:
      return "string '" + text_ + "'";
    default:
      return std::string(kind_name(kind_)) + " " + text_;
  }
}

std::string ConfigNode::where() const {
  std::string out = origin_;
  if (line_ > 0 && !out.empty()) out += ":" + std::to_string(line_);
  if (!path_.empty()) out += out.empty() ? path_ : ": " + path_;
  return out;
}

void ConfigNode::fail(const std::string& message) const {
  std::string prefix = where();
  throw ConfigError(prefix.empty() ? message : prefix + ": " + message);
}

const ConfigNode& ConfigNode::operator[](size_t index) const {
  EFFLOW_CHECK(index < children_.size()) << "index " << index << " of " << children_.size();
  return children_[index];
}

const std::string& ConfigNode::key(size_t index) const {
  EFFLOW_CHECK(is_map() && index < keys_.size()) << "key " << index << " of a " << kind_name(kind_);
  return keys_[index];
}

std::vector<std::string> ConfigNode::keys() const { return keys_; }

const ConfigNode* ConfigNode::find(const std::string& key) const {
  if (is_null()) return nullptr;
  if (!is_map()) fail("expected a map, got " + describe());
  auto it = index_.find(key);
  return it == index_.end() ? nullptr : &children_[it->second];
}

ConfigNode* ConfigNode::mutable_find(const std::string& key) {
  return const_cast<ConfigNode*>(static_cast<const ConfigNode*>(this)->find(key));
}

const ConfigNode& ConfigNode::at(const std::string& key) const {
  const ConfigNode* child = find(key);
  if (child == nullptr) fail("missing key '" + key + "'");
  return *child;
}

const ConfigNode* ConfigNode::find_path(const std::string& dotted) const {
  const ConfigNode* node = this;
  std::stringstream stream(dotted);
  std::string part;
  while (node != nullptr && std::getline(stream, part, '.')) node = node->find(part);
  return node;
}

bool ConfigNode::as_bool() const {
  if (kind_ != Kind::kBool) fail("expected bool (true or false), got " + describe());
  return bool_;
}

int64_t ConfigNode::as_int() const {
  if (kind_ != Kind::kInt) fail("expected int, got " + describe());
  return int_;
}

double ConfigNode::as_double() const {
  if (kind_ == Kind::kInt) return static_cast<double>(int_);
  if (kind_ != Kind::kDouble) fail("expected double, got " + describe());
  return double_;
}

const std::string& ConfigNode::as_string() const {
  if (kind_ != Kind::kString) {
    fail("expected string, got " + describe() +
         (is_scalar() ? " (quote it to make it a string)" : ""));
  }
  return text_;
}

namespace {
template <class T, class Read>
std::vector<T> read_list(const ConfigNode& node, const char* what, Read read) {
  if (!node.is_list()) {
    node.fail(std::string("expected ") + what + " such as [1, 2], got " + node.describe());
  }
  std::vector<T> out;
  for (size_t i = 0; i < node.size(); ++i) out.push_back(read(node[i]));
  return out;
}
}  // namespace

std::vector<int64_t> ConfigNode::as_int_list() const {
  return read_list<int64_t>(*this, "int list", [](const ConfigNode& n) { return n.as_int(); });
}
std::vector<double> ConfigNode::as_double_list() const {
  return read_list<double>(*this, "double list", [](const ConfigNode& n) { return n.as_double(); });
}
std::vector<std::string> ConfigNode::as_string_list() const {
  return read_list<std::string>(*this, "string list",
                                [](const ConfigNode& n) { return n.as_string(); });
}

ParamValue ConfigNode::as_param(ParamType type) const {
  switch (type) {
    case ParamType::kBool:
      return as_bool();
    case ParamType::kInt:
      return as_int();
    case ParamType::kDouble:
      return as_double();
    case ParamType::kString:
      return as_string();
    case ParamType::kIntList:
      return as_int_list();
    case ParamType::kDoubleList:
      return as_double_list();
    case ParamType::kStringList:
      return as_string_list();
  }
  return ParamValue();
}

void ConfigNode::assign_path(const std::string& path) {
  path_ = path;
  for (size_t i = 0; i < children_.size(); ++i) {
    children_[i].assign_path(is_map() ? join_key_path(path, keys_[i]) : item_path(path, i));
  }
}

ConfigNode& ConfigNode::set(const std::string& key, ConfigNode value) {
  if (is_null()) kind_ = Kind::kMap;
  EFFLOW_CHECK(is_map()) << "set('" << key << "') on a " << kind_name(kind_) << " at '" << path_
                         << "'";
  value.assign_path(join_key_path(path_, key));
  if (auto it = index_.find(key); it != index_.end()) {
    return children_[it->second] = std::move(value);
  }
  return append(key, std::move(value));
}

ConfigNode& ConfigNode::append(const std::string& key, ConfigNode value) {
  index_.emplace(key, keys_.size());
  keys_.push_back(key);
  children_.push_back(std::move(value));
  return children_.back();
}

void ConfigNode::reindex() {
  index_.clear();
  for (size_t i = 0; i < keys_.size(); ++i) index_.emplace(keys_[i], i);
}

bool ConfigNode::erase(const std::string& key) {
  auto it = index_.find(key);
  if (it == index_.end()) return false;
  const auto at = static_cast<std::ptrdiff_t>(it->second);
  keys_.erase(keys_.begin() + at);
  children_.erase(children_.begin() + at);
  reindex();
  return true;
}

void ConfigNode::push_back(ConfigNode value) {
  if (is_null()) kind_ = Kind::kList;
  EFFLOW_CHECK(is_list()) << "push_back on a " << kind_name(kind_) << " at '" << path_ << "'";
  value.assign_path(item_path(path_, children_.size()));
  children_.push_back(std::move(value));
}

void ConfigNode::set_origin(const std::string& origin, int line) {
  origin_ = origin;
  line_ = line;
}

void ConfigNode::replace_keeping_path(const ConfigNode& value) {
  std::string path = path_;
  *this = value;
  assign_path(path);
}

bool ConfigNode::same_value(const ConfigNode& other) const {
  if (kind_ != other.kind_ || children_.size() != other.children_.size()) return false;
  switch (kind_) {
    case Kind::kNull:
      return true;
    case Kind::kBool:
      return bool_ == other.bool_;
    case Kind::kInt:
      return int_ == other.int_;
    case Kind::kDouble:
      return double_ == other.double_ || (std::isnan(double_) && std::isnan(other.double_));
    case Kind::kString:
      return text_ == other.text_;
    case Kind::kList:
    case Kind::kMap:
      if (keys_ != other.keys_) return false;
      for (size_t i = 0; i < children_.size(); ++i) {
        if (!children_[i].same_value(other.children_[i])) return false;
      }
      return true;
  }
  return false;
}

}  // namespace efflow
