#include "efflow/runtime/bundle.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "efflow/base/checksum.h"
#include "efflow/nn/serialize.h"
#include "efflow/policy/pose.h"
#include "efflow/registry/schema.h"

#ifndef EFFLOW_VERSION_STRING
#define EFFLOW_VERSION_STRING "unknown"
#endif

namespace efflow {
namespace {

using Json = nlohmann::ordered_json;

constexpr char kMagic[8] = {'E', 'F', 'F', 'L', 'O', 'W', 'P', 'B'};
// The most a bundle may declare (a C8 UNet of the paper's width is ~4.6M parameters): sizes
// past these are damage, not a policy, and are refused before anything is allocated.
constexpr uint64_t kMaxHeaderBytes = 64ull << 20;
constexpr uint64_t kMaxDataBytes = 4ull << 30;
constexpr size_t kMaxTensors = 100000;

void put_u32(std::string& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void put_u64(std::string& out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

// --- ConfigNode <-> JSON (the component blocks) ---

Json node_to_json(const ConfigNode& node) {
  switch (node.kind()) {
    case ConfigNode::Kind::kNull:
      return nullptr;
    case ConfigNode::Kind::kBool:
      return node.as_bool();
    case ConfigNode::Kind::kInt:
      return node.as_int();
    case ConfigNode::Kind::kDouble:
      return node.as_double();
    case ConfigNode::Kind::kString:
      return node.as_string();
    case ConfigNode::Kind::kList: {
      Json list = Json::array();
      for (size_t i = 0; i < node.size(); ++i) list.push_back(node_to_json(node[i]));
      return list;
    }
    case ConfigNode::Kind::kMap: {
      Json map = Json::object();
      for (size_t i = 0; i < node.size(); ++i) map[node.key(i)] = node_to_json(node[i]);
      return map;
    }
  }
  return nullptr;
}

// `origin` names the bundle in the messages of the plugin that reads the block.
ConfigNode json_to_node(const Json& j, const std::string& origin) {
  ConfigNode node;
  if (j.is_null()) {
    node = ConfigNode();
  } else if (j.is_boolean()) {
    node = ConfigNode::from_bool(j.get<bool>());
  } else if (j.is_number_integer()) {
    node = ConfigNode::from_int(j.get<int64_t>());
  } else if (j.is_number()) {
    node = ConfigNode::from_double(j.get<double>());
  } else if (j.is_string()) {
    node = ConfigNode::from_string(j.get<std::string>());
  } else if (j.is_array()) {
    node = ConfigNode::list();
    for (const Json& item : j) node.push_back(json_to_node(item, origin));
  } else {
    node = ConfigNode::map();
    for (auto it = j.begin(); it != j.end(); ++it) {
      node.set(it.key(), json_to_node(it.value(), origin));
    }
  }
  node.set_origin(origin, 0);
  return node;
}

// --- the header's parts ---

Json layout_json(const PlanarLayout& layout) {
  Json vectors = Json::array();
  for (const auto& [x, y] : layout.vectors) vectors.push_back({x, y});
  return {{"vectors", vectors}, {"scalars", layout.scalars}};
}

Json shapes_json(const PolicyShapes& s) {
  Json observations = Json::object();
  for (const auto& [key, spec] : s.observations) {
    observations[key] = {{"shape", spec.shape},
                         {"layout", layout_json(spec.layout)},
                         {"is_image", spec.is_image},
                         {"turns_with_scene", spec.turns_with_scene}};
  }
  return {{"action_dim", s.action_dim},   {"horizon", s.horizon},
          {"obs_horizon", s.obs_horizon}, {"action_layout", layout_json(s.action_layout)},
          {"observations", observations}, {"time_embedding_scale", s.time_embedding_scale},
          {"second_time", s.second_time}};
}

Json decision_json(const DecisionSpec& d) {
  Json features = Json::array();
  for (const ObservationFeature& f : d.features) {
    features.push_back({{"key", f.key},
                        {"symmetry", symmetry_name(f.symmetry)},
                        {"dtype", f.image ? "uint8" : "float32"},
                        {"raw_shape", f.raw_shape},
                        {"feature_shape", f.feature_shape},
                        {"layout", layout_json(f.layout)},
                        {"image", f.image}});
  }
  const CandidateSelectionOptions& c = d.selection;
  return {{"observations", features},     {"candidates", c.candidates},
          {"reset_every", c.reset_every}, {"overlap_from", c.overlap_from},
          {"overlap", c.overlap},         {"execute_from", c.execute_from},
          {"execute", c.execute},         {"nfe", c.nfe}};
}

// Reads the header with messages that name the bundle and the field.
class HeaderReader {
 public:
  explicit HeaderReader(std::string name) : name_(std::move(name)) {}

  [[noreturn]] void fail(const std::string& where, const std::string& what) const {
    throw UserError(name_ + ": header " + where + ": " + what);
  }
  const Json& at(const Json& j, const std::string& key, const std::string& where) const {
    if (!j.is_object()) fail(where, "expected an object");
    auto it = j.find(key);
    if (it == j.end()) fail(where.empty() ? key : where + "." + key, "missing");
    return *it;
  }
  int64_t integer(const Json& j, const std::string& key, const std::string& where, int64_t low,
                  int64_t high) const {
    const Json& v = at(j, key, where);
    const std::string path = where.empty() ? key : where + "." + key;
    if (!v.is_number_integer()) fail(path, "expected an integer");
    const int64_t x = v.get<int64_t>();
    if (x < low || x > high) {
      fail(path, "expected " + std::to_string(low) + ".." + std::to_string(high) + ", got " +
                     std::to_string(x));
    }
    return x;
  }
  double number(const Json& j, const std::string& key, const std::string& where) const {
    const Json& v = at(j, key, where);
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      fail(where + "." + key, "expected a finite number");
    }
    return v.get<double>();
  }
  bool boolean(const Json& j, const std::string& key, const std::string& where) const {
    const Json& v = at(j, key, where);
    if (!v.is_boolean()) fail(where + "." + key, "expected true or false");
    return v.get<bool>();
  }
  std::string text(const Json& j, const std::string& key, const std::string& where) const {
    const Json& v = at(j, key, where);
    if (!v.is_string()) fail(where.empty() ? key : where + "." + key, "expected a string");
    return v.get<std::string>();
  }
  Shape shape(const Json& j, const std::string& key, const std::string& where) const {
    const Json& v = at(j, key, where);
    const std::string path = where + "." + key;
    if (!v.is_array() || v.size() > static_cast<size_t>(kMaxDims)) {
      fail(path, "expected a list of at most " + std::to_string(kMaxDims) + " sizes");
    }
    Shape s;
    int64_t numel = 1;
    for (const Json& d : v) {
      if (!d.is_number_integer() || d.get<int64_t>() < 0 || d.get<int64_t>() > (1ll << 31)) {
        fail(path, "expected sizes 0..2^31");
      }
      s.push_back(d.get<int64_t>());
      numel = s.back() == 0 ? 0 : numel;
      if (numel != 0 && numel > (int64_t{1} << 40) / std::max<int64_t>(1, s.back())) {
        fail(path, "too many elements");
      }
      numel *= s.back();
    }
    return s;
  }
  // Indices 0..dim-1 each once, dim = `expected` (or any when negative).
  PlanarLayout layout(const Json& j, const std::string& key, const std::string& where,
                      int64_t expected) const {
    const Json& v = at(j, key, where);
    const std::string path = where + "." + key;
    PlanarLayout layout;
    const Json& vectors = at(v, "vectors", path);
    const Json& scalars = at(v, "scalars", path);
    if (!vectors.is_array() || !scalars.is_array() || vectors.size() + scalars.size() > 100000) {
      fail(path, "expected lists of vectors and scalars");
    }
    for (const Json& pair : vectors) {
      if (!pair.is_array() || pair.size() != 2 || !pair[0].is_number_integer() ||
          !pair[1].is_number_integer()) {
        fail(path, "expected [x, y] index pairs");
      }
      layout.vectors.emplace_back(pair[0].get<int64_t>(), pair[1].get<int64_t>());
    }
    for (const Json& s : scalars) {
      if (!s.is_number_integer()) fail(path, "expected integer scalar indices");
      layout.scalars.push_back(s.get<int64_t>());
    }
    const int64_t dim = layout.dim();
    if (expected >= 0 && dim != 0 && dim != expected) {
      fail(path, "covers " + std::to_string(dim) + " values of " + std::to_string(expected));
    }
    std::vector<int> seen(static_cast<size_t>(dim), 0);
    auto mark = [&](int64_t i) {
      if (i < 0 || i >= dim || seen[static_cast<size_t>(i)]++ != 0) {
        fail(path, "index " + std::to_string(i) + " outside 0.." + std::to_string(dim - 1) +
                       " or used twice");
      }
    };
    for (const auto& [x, y] : layout.vectors) {
      mark(x);
      mark(y);
    }
    for (int64_t s : layout.scalars) mark(s);
    return layout;
  }

 private:
  std::string name_;
};

ObservationSymmetry symmetry_from_key(const HeaderReader& r, const std::string& key,
                                      const std::string& where) {
  for (ObservationSymmetry s : {ObservationSymmetry::kPosition, ObservationSymmetry::kQuaternion,
                                ObservationSymmetry::kPlanarPoints, ObservationSymmetry::kInvariant,
                                ObservationSymmetry::kNotEquivariant}) {
    if (key == symmetry_name(s)) return s;
  }
  r.fail(where, "unknown symmetry '" + key + "'");
}

PolicyShapes read_shapes(const HeaderReader& r, const Json& j) {
  PolicyShapes s;
  s.action_dim = r.integer(j, "action_dim", "shapes", 1, 4096);
  s.horizon = r.integer(j, "horizon", "shapes", 1, 100000);
  s.obs_horizon = r.integer(j, "obs_horizon", "shapes", 1, 100000);
  s.action_layout = r.layout(j, "action_layout", "shapes", s.action_dim);
  const Json& observations = r.at(j, "observations", "shapes");
  if (!observations.is_object()) r.fail("shapes.observations", "expected an object");
  for (auto it = observations.begin(); it != observations.end(); ++it) {
    const std::string where = "shapes.observations." + it.key();
    ObservationSpec spec;
    spec.shape = r.shape(it.value(), "shape", where);
    spec.is_image = r.boolean(it.value(), "is_image", where);
    spec.layout =
        r.layout(it.value(), "layout", where, spec.is_image ? -1 : shape_numel(spec.shape));
    spec.turns_with_scene = r.boolean(it.value(), "turns_with_scene", where);
    s.observations[it.key()] = spec;
  }
  s.time_embedding_scale = r.number(j, "time_embedding_scale", "shapes");
  s.second_time = r.boolean(j, "second_time", "shapes");
  return s;
}

DecisionSpec read_decision(const HeaderReader& r, const Json& j, const PolicyShapes& shapes) {
  DecisionSpec d;
  const Json& features = r.at(j, "observations", "decision");
  if (!features.is_array() || features.empty()) {
    r.fail("decision.observations", "expected a list of at least one observation");
  }
  std::set<std::string> keys;
  for (size_t i = 0; i < features.size(); ++i) {
    const std::string where = "decision.observations[" + std::to_string(i) + "]";
    const Json& f = features[i];
    ObservationFeature feature;
    feature.key = r.text(f, "key", where);
    if (!keys.insert(feature.key).second) r.fail(where, "'" + feature.key + "' twice");
    feature.symmetry = symmetry_from_key(r, r.text(f, "symmetry", where), where);
    feature.raw_shape = r.shape(f, "raw_shape", where);
    feature.feature_shape = r.shape(f, "feature_shape", where);
    feature.image = r.boolean(f, "image", where);
    feature.layout = r.layout(f, "layout", where, feature.feature_size());
    const std::string dtype = r.text(f, "dtype", where);
    if (dtype != (feature.image ? "uint8" : "float32")) {
      r.fail(where + ".dtype", "expected " + std::string(feature.image ? "uint8" : "float32"));
    }
    // The conversion must produce what the network was built for.
    auto spec = shapes.observations.find(feature.key);
    if (spec == shapes.observations.end() || spec->second.shape != feature.feature_shape ||
        spec->second.is_image != feature.image) {
      r.fail(where, "'" + feature.key + "' is not an observation of the policy's shapes");
    }
    if (feature.image) {
      if (feature.raw_shape.size() != 3 || feature.raw_shape[2] != 3 ||
          feature.feature_shape.size() != 3 || feature.feature_shape[0] != 3 ||
          feature.feature_shape[1] > feature.raw_shape[0] ||
          feature.feature_shape[1] > feature.raw_shape[1] ||
          feature.feature_shape[1] != feature.feature_shape[2]) {
        r.fail(where, "expected [H, W, 3] bytes and a [3, crop, crop] patch that fits");
      }
    } else {
      // The raw -> feature conversion of its symmetry must give the recorded feature shape.
      ObservationFeature expected;
      try {
        expected = observation_feature(feature.key, feature.symmetry, feature.raw_shape);
      } catch (const UserError& e) {
        r.fail(where, e.what());
      }
      if (expected.feature_shape != feature.feature_shape) {
        r.fail(where, "a " + std::string(symmetry_name(feature.symmetry)) + " observation of " +
                          shape_string(feature.raw_shape) + " is not " +
                          shape_string(feature.feature_shape));
      }
    }
    d.features.push_back(std::move(feature));
  }
  if (keys.size() != shapes.observations.size()) {
    r.fail("decision.observations", "do not cover every observation of the policy's shapes");
  }
  CandidateSelectionOptions& c = d.selection;
  c.candidates = r.integer(j, "candidates", "decision", 1, 1024);
  c.reset_every = r.integer(j, "reset_every", "decision", 1, 1000000);
  c.overlap_from = r.integer(j, "overlap_from", "decision", 0, shapes.horizon);
  c.overlap = r.integer(j, "overlap", "decision", 1, shapes.horizon);
  c.execute_from = r.integer(j, "execute_from", "decision", 0, shapes.horizon);
  c.execute = r.integer(j, "execute", "decision", 1, shapes.horizon);
  c.nfe = static_cast<int>(r.integer(j, "nfe", "decision", 1, 100000));
  try {
    c.check(shapes.horizon);
  } catch (const UserError& e) {
    r.fail("decision", e.what());
  }
  return d;
}

// Little-endian reads with bounds.
class ByteReader {
 public:
  ByteReader(std::span<const uint8_t> bytes, const std::string& name) : b_(bytes), name_(name) {}
  void need(uint64_t n, const char* what) const {
    if (n > b_.size() - pos_) {
      throw UserError(name_ + ": truncated (" + what + " needs " + std::to_string(n) + " bytes, " +
                      std::to_string(b_.size() - pos_) + " left)");
    }
  }
  uint64_t uint(int bytes, const char* what) {
    need(static_cast<uint64_t>(bytes), what);
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= static_cast<uint64_t>(b_[pos_ + i]) << (8 * i);
    pos_ += static_cast<size_t>(bytes);
    return v;
  }
  std::span<const uint8_t> take(uint64_t n, const char* what) {
    need(n, what);
    std::span<const uint8_t> s = b_.subspan(pos_, static_cast<size_t>(n));
    pos_ += static_cast<size_t>(n);
    return s;
  }
  size_t pos() const { return pos_; }

 private:
  std::span<const uint8_t> b_;
  const std::string& name_;
  size_t pos_ = 0;
};

}  // namespace

PolicyComponents create_policy_components(const ConfigNode& policy_block,
                                          FieldPrediction prediction, const Registry& registry) {
  PolicyComponents c;
  c.encoder = create_plugin<Encoder>(registry, policy_block.at("encoder"), &c.encoder_label);
  c.field =
      create_plugin<VelocityField>(registry, policy_block.at("velocity_field"), &c.field_label);
  c.objective =
      create_plugin<Objective>(registry, policy_block.at("objective"), &c.objective_label);
  c.prediction = prediction;
  if (const ConfigNode* sampler = policy_block.find("sampler")) {
    c.sampler = create_plugin<Sampler>(registry, *sampler, &c.sampler_label);
  } else {
    ConfigNode block = ConfigNode::map();
    block.set("type", ConfigNode::from_string(c.objective->default_sampler()));
    c.sampler = create_plugin<Sampler>(registry, block, &c.sampler_label);
  }
  return c;
}

PolicyBundle make_policy_bundle(const Policy& policy, const ConfigNode& policy_block,
                                DecisionSpec decision, std::string config_hash,
                                std::string source) {
  PolicyBundle b;
  b.efflow_version = EFFLOW_VERSION_STRING;
  b.config_hash = std::move(config_hash);
  b.source = std::move(source);
  b.encoder = policy_block.at("encoder");
  b.velocity_field = policy_block.at("velocity_field");
  b.objective = policy_block.at("objective");
  if (const ConfigNode* sampler = policy_block.find("sampler")) {
    b.sampler = *sampler;
  } else {
    b.sampler = ConfigNode::map();
    b.sampler.set("type", ConfigNode::from_string(policy.objective().default_sampler()));
  }
  b.prediction = policy.prediction();
  b.shapes = policy.shapes();
  b.decision = std::move(decision);
  for (const auto& [name, p] : policy.network().named_parameters()) {
    b.tensors.emplace_back("params/" + name, p.detach().clone());
  }
  for (const auto& [name, t] : policy.network().named_buffers()) {
    b.tensors.emplace_back("buffers/" + name, t.detach().clone());
  }
  return b;
}

std::string serialize_policy_bundle(const PolicyBundle& b) {
  Json table = Json::array();
  std::string data;
  for (const auto& [name, t] : b.tensors) {
    const size_t bytes = static_cast<size_t>(t.numel()) * dtype_size(t.dtype());
    table.push_back({{"name", name},
                     {"dtype", dtype_name(t.dtype())},
                     {"shape", t.shape()},
                     {"offset", data.size()}});
    const char* raw = t.dtype() == DType::kFloat32
                          ? reinterpret_cast<const char*>(t.data<float>())
                          : reinterpret_cast<const char*>(t.data<double>());
    data.append(raw, bytes);
  }
  Json header = {
      {"format", "efflow policy bundle"},
      {"efflow_version", b.efflow_version},
      {"config_hash", b.config_hash},
      {"source", b.source},
      {"components",
       {{"encoder", node_to_json(b.encoder)},
        {"velocity_field", node_to_json(b.velocity_field)},
        {"objective", node_to_json(b.objective)},
        {"sampler", node_to_json(b.sampler)}}},
      {"prediction", {{"target", to_string(b.prediction.target)}, {"clamp", b.prediction.clamp}}},
      {"shapes", shapes_json(b.shapes)},
      {"decision", decision_json(b.decision)},
      {"action", {{"conversion", "pose10_to_task7"}, {"dim", 7}}},
      {"tensors", table}};
  const std::string text = header.dump(1);
  std::string out(kMagic, sizeof kMagic);
  put_u32(out, b.format_version);
  put_u32(out, 0);
  put_u64(out, text.size());
  out += text;
  put_u64(out, data.size());
  out += data;
  put_u64(out, fnv1a64(out.data(), out.size()));
  return out;
}

PolicyBundle parse_policy_bundle(std::span<const uint8_t> bytes, const std::string& name) {
  ByteReader in(bytes, name);
  const std::span<const uint8_t> magic = in.take(sizeof kMagic, "the magic");
  if (std::memcmp(magic.data(), kMagic, sizeof kMagic) != 0) {
    throw UserError(name + ": not an efflow policy bundle (efflow export writes one)");
  }
  PolicyBundle b;
  b.format_version = static_cast<uint32_t>(in.uint(4, "the format version"));
  if (b.format_version == 0 || b.format_version > kBundleFormatVersion) {
    throw UserError(name + ": bundle format version " + std::to_string(b.format_version) +
                    "; this efflow reads versions 1.." + std::to_string(kBundleFormatVersion) +
                    " (export it again with this efflow, or update efflow)");
  }
  in.uint(4, "the reserved word");
  // The checksum first: a damaged file is one message, not whichever field it broke.
  if (bytes.size() < in.pos() + 8) throw UserError(name + ": truncated (no checksum)");
  const size_t body = bytes.size() - 8;
  uint64_t stored = 0;
  for (int i = 0; i < 8; ++i) stored |= static_cast<uint64_t>(bytes[body + i]) << (8 * i);
  const uint64_t header_bytes = in.uint(8, "the header size");
  if (header_bytes > kMaxHeaderBytes) {
    throw UserError(name + ": header of " + std::to_string(header_bytes) +
                    " bytes (damaged? at most " + std::to_string(kMaxHeaderBytes) + ")");
  }
  if (fnv1a64(bytes.data(), body) != stored) {
    throw UserError(name + ": checksum mismatch (the file is damaged or truncated)");
  }
  const std::span<const uint8_t> header_text = in.take(header_bytes, "the header");
  const uint64_t data_bytes = in.uint(8, "the data size");
  if (data_bytes > kMaxDataBytes)
    throw UserError(name + ": data of " + std::to_string(data_bytes) + " bytes");
  const std::span<const uint8_t> data = in.take(data_bytes, "the tensor data");
  if (in.pos() != body) throw UserError(name + ": bytes after the tensor data");

  Json h;
  try {
    h = Json::parse(header_text.begin(), header_text.end());
  } catch (const nlohmann::json::exception& e) {
    throw UserError(name + ": header is not JSON (" + std::string(e.what()) + ")");
  }
  const HeaderReader r(name);
  if (r.text(h, "format", "") != "efflow policy bundle") r.fail("format", "unexpected value");
  b.efflow_version = r.text(h, "efflow_version", "");
  b.config_hash = r.text(h, "config_hash", "");
  b.source = r.text(h, "source", "");
  const Json& components = r.at(h, "components", "");
  const std::string origin = name + " (bundle)";
  for (const char* part : {"encoder", "velocity_field", "objective", "sampler"}) {
    const Json& block = r.at(components, part, "components");
    if (!block.is_object() || !block.contains("type") || !block["type"].is_string()) {
      r.fail(std::string("components.") + part, "expected a plugin block with a type");
    }
    ConfigNode node = json_to_node(block, origin);
    if (std::string(part) == "encoder") b.encoder = node;
    if (std::string(part) == "velocity_field") b.velocity_field = node;
    if (std::string(part) == "objective") b.objective = node;
    if (std::string(part) == "sampler") b.sampler = node;
  }
  const Json& prediction = r.at(h, "prediction", "");
  try {
    b.prediction.target = prediction_target_from_string(r.text(prediction, "target", "prediction"));
  } catch (const UserError& e) {
    r.fail("prediction.target", e.what());
  }
  b.prediction.clamp = r.number(prediction, "clamp", "prediction");
  if (!(b.prediction.clamp > 0 && b.prediction.clamp < 1)) {
    r.fail("prediction.clamp", "expected a value in (0, 1)");
  }
  b.shapes = read_shapes(r, r.at(h, "shapes", ""));
  b.decision = read_decision(r, r.at(h, "decision", ""), b.shapes);
  const Json& action = r.at(h, "action", "");
  if (r.text(action, "conversion", "action") != "pose10_to_task7" ||
      b.shapes.action_dim != kPoseActionDim) {
    r.fail("action", "expected the 10-D pose converted to the task's 7-D action");
  }
  const Json& table = r.at(h, "tensors", "");
  if (!table.is_array() || table.size() > kMaxTensors) r.fail("tensors", "expected a list");
  std::set<std::string> names;
  for (size_t i = 0; i < table.size(); ++i) {
    const std::string where = "tensors[" + std::to_string(i) + "]";
    const Json& t = table[i];
    const std::string tensor_name = r.text(t, "name", where);
    if (!names.insert(tensor_name).second) r.fail(where, "'" + tensor_name + "' twice");
    const std::string dtype = r.text(t, "dtype", where);
    if (dtype != "float32" && dtype != "float64")
      r.fail(where + ".dtype", "expected float32 or float64");
    const DType type = dtype == "float32" ? DType::kFloat32 : DType::kFloat64;
    const Shape shape = r.shape(t, "shape", where);
    const uint64_t offset =
        static_cast<uint64_t>(r.integer(t, "offset", where, 0, static_cast<int64_t>(data_bytes)));
    const uint64_t size = static_cast<uint64_t>(shape_numel(shape)) * dtype_size(type);
    if (size > data_bytes - offset) {
      r.fail(where, "'" + tensor_name + "' runs past the end of the data");
    }
    Tensor tensor = Tensor::empty(shape, type);
    char* dst = type == DType::kFloat32 ? reinterpret_cast<char*>(tensor.data<float>())
                                        : reinterpret_cast<char*>(tensor.data<double>());
    std::memcpy(dst, data.data() + offset, static_cast<size_t>(size));
    b.tensors.emplace_back(tensor_name, std::move(tensor));
  }
  return b;
}

PolicyBundle read_policy_bundle(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw UserError(path + ": cannot open the policy bundle");
  std::ostringstream text;
  text << file.rdbuf();
  if (file.bad()) throw UserError(path + ": cannot read the policy bundle");
  const std::string bytes = text.str();
  return parse_policy_bundle(
      std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()), path);
}

LoadedPolicy load_policy_bundle(const PolicyBundle& b, const Registry& registry) {
  ConfigNode block = ConfigNode::map();
  block.set("encoder", b.encoder);
  block.set("velocity_field", b.velocity_field);
  block.set("objective", b.objective);
  block.set("sampler", b.sampler);
  LoadedPolicy loaded;
  loaded.source = b.source;
  Rng rng(0);  // the initial weights are replaced by the bundle's
  loaded.policy = std::make_unique<Policy>(create_policy_components(block, b.prediction, registry),
                                           b.shapes, rng);
  nn::Archive archive;
  for (const auto& [name, t] : b.tensors) {
    if (t.dtype() == DType::kFloat32) {
      for (int64_t i = 0; i < t.numel(); ++i) {
        if (!std::isfinite(t.data<float>()[i])) {
          throw UserError(b.source + ": tensor " + name + " holds a non-finite value");
        }
      }
    }
    archive.put(name, t);
  }
  try {
    nn::read_module(archive, "", loaded.policy->network());
  } catch (const UserError& e) {
    throw UserError(b.source + ": the bundle's tensors do not fit its policy: " + e.what());
  }
  loaded.policy->network().eval();
  loaded.decision = b.decision;
  // A runtime checks the decision settings against the rebuilt policy now, not at first act.
  DecisionRuntime check(*loaded.policy, loaded.decision);
  return loaded;
}

}  // namespace efflow
