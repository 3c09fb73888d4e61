// YAML reading into ConfigNode trees (yaml-cpp stays in this file), composition, overrides and
// dumping. The tree itself is base/config_node.cc.
#include "efflow/config/config.h"

#include <dlfcn.h>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "efflow/base/atomic_file.h"
#include "efflow/registry/registry.h"

namespace fs = std::filesystem;

namespace efflow {

// ---------------------------------------------------------------------------------------------
// Scalars: the YAML 1.2 core schema (so `yes` is a string and `1e-4` a double), decided here
// rather than by yaml-cpp, whose conversions follow YAML 1.1.

namespace {

enum class PlainKind {
  kNull,
  kBool,
  kInt,
  kDouble,
  kString,
  kIntOutOfRange,
  kDoubleOutOfRange,  // beyond the largest double, or so small it would read as 0
};

struct PlainScalar {
  PlainKind kind = PlainKind::kString;
  bool bool_value = false;
  int64_t int_value = 0;
  double double_value = 0.0;
};

PlainScalar resolve_plain(const std::string& text) {
  static const std::regex decimal_int("[-+]?[0-9]+");
  static const std::regex octal_int("0o[0-7]+");
  static const std::regex hex_int("0x[0-9a-fA-F]+");
  static const std::regex number_double(R"([-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?)");
  static const std::regex infinity(R"([-+]?\.(inf|Inf|INF))");
  static const std::regex not_a_number(R"(\.(nan|NaN|NAN))");
  PlainScalar out;
  if (text.empty() || text == "~" || text == "null" || text == "Null" || text == "NULL") {
    out.kind = PlainKind::kNull;
  } else if (text == "true" || text == "True" || text == "TRUE") {
    out.kind = PlainKind::kBool;
    out.bool_value = true;
  } else if (text == "false" || text == "False" || text == "FALSE") {
    out.kind = PlainKind::kBool;
  } else if (std::regex_match(text, decimal_int) || std::regex_match(text, octal_int) ||
             std::regex_match(text, hex_int)) {
    int base = 10;
    size_t start = 0;
    bool negative = false;
    if (text[0] == '+' || text[0] == '-') {
      negative = text[0] == '-';
      start = 1;
    }
    if (text.rfind("0o", 0) == 0) base = 8, start = 2;
    if (text.rfind("0x", 0) == 0) base = 16, start = 2;
    // Parse the magnitude as unsigned so that INT64_MIN is accepted.
    uint64_t magnitude = 0;
    auto result = std::from_chars(text.data() + start, text.data() + text.size(), magnitude, base);
    const uint64_t limit = negative ? uint64_t{1} << 63 : (uint64_t{1} << 63) - 1;
    if (result.ec != std::errc() || magnitude > limit) {
      out.kind = PlainKind::kIntOutOfRange;
    } else {
      out.kind = PlainKind::kInt;
      out.int_value =
          negative ? static_cast<int64_t>(0 - magnitude) : static_cast<int64_t>(magnitude);
    }
  } else if (std::regex_match(text, number_double)) {
    size_t start = text[0] == '+' ? 1 : 0;
    // from_chars leaves the value untouched on overflow and underflow: reading that as 0 would
    // turn `lr: 1e999` into a learning rate of 0 without a word.
    auto result = std::from_chars(text.data() + start, text.data() + text.size(), out.double_value);
    out.kind = result.ec == std::errc() ? PlainKind::kDouble : PlainKind::kDoubleOutOfRange;
  } else if (std::regex_match(text, infinity)) {
    out.kind = PlainKind::kDouble;
    out.double_value = text[0] == '-' ? -HUGE_VAL : HUGE_VAL;
  } else if (std::regex_match(text, not_a_number)) {
    out.kind = PlainKind::kDouble;
    out.double_value = std::nan("");
  }
  return out;
}

// Strings that another YAML reader (or ours) would take for something else are quoted.
bool needs_quotes(const std::string& text) {
  if (resolve_plain(text).kind != PlainKind::kString) return true;
  std::string lower = text;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static const std::set<std::string> yaml11_words = {"yes", "no", "on", "off", "y", "n"};
  return yaml11_words.count(lower) > 0;
}

std::string item_path(const std::string& path, size_t index) {
  return path + "[" + std::to_string(index) + "]";
}

// A key is printed back into config.yaml and named in messages: control bytes, whitespace and
// bytes outside printable ASCII would not read back as the same key (found by fuzz_config), so
// they are refused. "" when `key` is a usable key.
std::string key_problem(const std::string& key) {
  if (key.empty()) return "keys must be non-empty";
  for (unsigned char c : key) {
    if (c == '.') return "keys contain no '.' (dots separate the parts of a key path)";
    if (c <= 0x20 || c >= 0x7f) {
      char code[8];
      std::snprintf(code, sizeof code, "0x%02x", c);
      return std::string("keys are printable ASCII without spaces (found byte ") + code + ")";
    }
  }
  return "";
}

// "" when `text` is well-formed UTF-8; else where it is not. YAML text is Unicode, and yaml-cpp
// writes a string with malformed bytes back as other bytes, so such a value would not read back
// the same from a run's config.yaml (found by fuzz_config).
std::string utf8_problem(const std::string& text) {
  const auto* s = reinterpret_cast<const unsigned char*>(text.data());
  const size_t n = text.size();
  for (size_t i = 0; i < n;) {
    const unsigned char c = s[i];
    size_t length = 0;
    uint32_t code = 0, least = 0;
    if (c < 0x80) {
      ++i;
      continue;
    } else if ((c & 0xe0) == 0xc0) {
      length = 2, code = c & 0x1f, least = 0x80;
    } else if ((c & 0xf0) == 0xe0) {
      length = 3, code = c & 0x0f, least = 0x800;
    } else if ((c & 0xf8) == 0xf0) {
      length = 4, code = c & 0x07, least = 0x10000;
    }
    bool ok = length > 0 && i + length <= n;
    for (size_t k = 1; ok && k < length; ++k) {
      ok = (s[i + k] & 0xc0) == 0x80;
      code = (code << 6) | (s[i + k] & 0x3f);
    }
    // Overlong forms, UTF-16 surrogates and code points past U+10FFFF are malformed too.
    if (ok) ok = code >= least && code <= 0x10ffff && !(code >= 0xd800 && code <= 0xdfff);
    if (!ok) {
      char where[64];
      std::snprintf(where, sizeof where, "byte 0x%02x at offset %zu", c, i);
      return where;
    }
    i += length;
  }
  return "";
}

// A C0 control byte or DEL, but tab and newline.
bool is_control(unsigned char c) { return (c < 0x20 && c != '\t' && c != '\n') || c == 0x7f; }

// "" when a scalar's text holds no control characters but tab and newline; else the first one.
// yaml-cpp writes a carriage return (and other C0 bytes) inside a plain string back as it is,
// where it reads as a line break, so the value would not read back the same from a run's
// config.yaml (found by fuzz_override).
std::string control_problem(const std::string& text) {
  for (unsigned char c : text) {
    if (is_control(c)) {
      char code[48];
      std::snprintf(code, sizeof code, "control byte 0x%02x", c);
      return code;
    }
  }
  return "";
}

// `text` for a one-line message, with the bytes `escape` picks written as \xNN.
template <class Pick>
std::string escaped(const std::string& text, Pick escape) {
  std::string out;
  for (unsigned char c : text) {
    if (escape(c)) {
      char code[8];
      std::snprintf(code, sizeof code, "\\x%02x", c);
      out += code;
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

// A key: every byte outside printable ASCII.
std::string escaped_key(const std::string& key) {
  return escaped(key, [](unsigned char c) { return c < 0x20 || c >= 0x7f; });
}

// An override: its control bytes (but newline and tab), so that a NUL does not cut the message
// short and a carriage return does not hide it; UTF-8 stays as it is.
std::string escaped_controls(const std::string& text) { return escaped(text, is_control); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// yaml-cpp -> ConfigNode

class ConfigBuilder {
 public:
  // Command-line values have no lines worth naming, so `with_lines` is false for them.
  ConfigBuilder(std::string origin, bool with_lines)
      : origin_(std::move(origin)), with_lines_(with_lines) {}

  ConfigNode convert(const YAML::Node& yaml, const std::string& path) const {
    ConfigNode node;
    node.origin_ = origin_;
    node.line_ = with_lines_ ? line_of(yaml) : 0;
    node.path_ = path;
    switch (yaml.Type()) {
      case YAML::NodeType::Undefined:
      case YAML::NodeType::Null:
        break;
      case YAML::NodeType::Scalar:
        convert_scalar(yaml, node);
        break;
      case YAML::NodeType::Sequence:
        node.kind_ = ConfigNode::Kind::kList;
        for (size_t i = 0; i < yaml.size(); ++i) {
          node.children_.push_back(convert(yaml[i], item_path(path, i)));
        }
        break;
      case YAML::NodeType::Map:
        node.kind_ = ConfigNode::Kind::kMap;
        for (const auto& item : yaml) {
          if (!item.first.IsScalar()) node.fail("map keys must be plain names");
          const std::string key = item.first.Scalar();
          const std::string child_path = join_key_path(path, key);
          // The map's key index finds a repeat in O(1), so a file with a million keys is read
          // (and refused by validation) in seconds, not in the hour a pairwise check takes.
          if (auto seen = node.index_.find(key); seen != node.index_.end()) {
            ConfigNode probe;
            probe.origin_ = origin_;
            probe.path_ = child_path;
            probe.line_ = with_lines_ ? line_of(item.first) : 0;
            probe.fail("duplicate key (first at line " +
                       std::to_string(node.children_[seen->second].line_) + ")");
          }
          if (const std::string problem = key_problem(key); !problem.empty()) {
            ConfigNode probe;
            probe.origin_ = origin_;
            probe.path_ = path;
            probe.line_ = with_lines_ ? line_of(item.first) : 0;
            probe.fail("key '" + escaped_key(key) + "': " + problem);
          }
          node.append(key, convert(item.second, child_path));
        }
        break;
    }
    return node;
  }

 private:
  static int line_of(const YAML::Node& yaml) {
    int line = yaml.Mark().line;
    return line >= 0 ? line + 1 : 0;
  }

  void convert_scalar(const YAML::Node& yaml, ConfigNode& node) const {
    const std::string& text = yaml.Scalar();
    if (const std::string problem = utf8_problem(text); !problem.empty()) {
      node.fail("expected UTF-8 text, found a malformed sequence (" + problem + ")");
    }
    if (const std::string problem = control_problem(text); !problem.empty()) {
      node.fail("expected printable text, found a " + problem);
    }
    const std::string& tag = yaml.Tag();
    const std::string core = "tag:yaml.org,2002:";
    if (tag == "!" || tag == core + "str") {  // quoted, or explicitly a string
      node.kind_ = ConfigNode::Kind::kString;
      node.text_ = text;
      return;
    }
    if (tag != "?" && tag != "" && tag.rfind(core, 0) != 0) {
      node.fail("unsupported YAML tag '" + tag + "'");
    }
    PlainScalar scalar = resolve_plain(text);
    node.text_ = text;
    switch (scalar.kind) {
      case PlainKind::kNull:
        node.kind_ = ConfigNode::Kind::kNull;
        node.text_.clear();
        break;
      case PlainKind::kBool:
        node.kind_ = ConfigNode::Kind::kBool;
        node.bool_ = scalar.bool_value;
        break;
      case PlainKind::kInt:
        node.kind_ = ConfigNode::Kind::kInt;
        node.int_ = scalar.int_value;
        node.double_ = static_cast<double>(scalar.int_value);
        break;
      case PlainKind::kDouble:
        node.kind_ = ConfigNode::Kind::kDouble;
        node.double_ = scalar.double_value;
        break;
      case PlainKind::kString:
        node.kind_ = ConfigNode::Kind::kString;
        break;
      case PlainKind::kIntOutOfRange:
        node.fail("integer " + text +
                  " is out of range (a 64-bit int holds -9223372036854775808 to "
                  "9223372036854775807)");
      case PlainKind::kDoubleOutOfRange:
        node.fail("number " + text +
                  " is out of range for a double (magnitudes from about 2.2e-308 to 1.8e308, "
                  "or 0)");
    }
    if (tag.rfind(core, 0) == 0) {
      const std::string wanted = tag.substr(core.size());
      const bool matches = (wanted == "int" && node.kind_ == ConfigNode::Kind::kInt) ||
                           (wanted == "float" && (node.kind_ == ConfigNode::Kind::kDouble ||
                                                  node.kind_ == ConfigNode::Kind::kInt)) ||
                           (wanted == "bool" && node.kind_ == ConfigNode::Kind::kBool) ||
                           (wanted == "null" && node.kind_ == ConfigNode::Kind::kNull);
      if (!matches) node.fail("value '" + text + "' is not a valid !!" + wanted);
      if (wanted == "float" && node.kind_ == ConfigNode::Kind::kInt) {
        node.kind_ = ConfigNode::Kind::kDouble;
        node.text_ = format_double(node.double_);
      }
    }
  }

  std::string origin_;
  bool with_lines_;
};

namespace {

// The 1-based line of the `---` that starts the document whose content is at 0-based line
// `content_line`, or of that content when no marker starts it (it follows a `...`).
int document_marker_line(const std::string& text, int content_line) {
  std::vector<std::string> lines;
  std::stringstream stream(text);
  for (std::string line; std::getline(stream, line);) lines.push_back(line);
  const int last = static_cast<int>(lines.size()) - 1;
  for (int i = std::min(content_line, last); i >= 0; --i) {
    const std::string& line = lines[static_cast<size_t>(i)];
    if (line.rfind("...", 0) == 0) break;  // the end of the previous document: no marker
    if (line.rfind("---", 0) == 0 &&
        (line.size() == 3 || std::isspace(static_cast<unsigned char>(line[3]))))
      return i + 1;
  }
  return content_line + 1;
}

// Notes where a second document starts and ignores every other event.
class DocumentCounter : public YAML::EventHandler {
 public:
  int documents = 0;
  YAML::Mark second;
  void OnDocumentStart(const YAML::Mark& mark) override {
    if (documents++ == 1) second = mark;
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

// Whether a line in (0, last_line] (0-based) starts with a document marker `---` or `...`.
bool has_document_marker(const std::string& text, int last_line) {
  std::stringstream stream(text);
  int index = 0;
  for (std::string line; std::getline(stream, line) && index <= last_line; ++index) {
    if (index > 0 && (line.rfind("---", 0) == 0 || line.rfind("...", 0) == 0)) return true;
  }
  return false;
}

// `root_path` is the key path the text is the value of ("" for a file; "train.lr" for the
// override train.lr=...), so that messages about its scalars name the key.
ConfigNode parse_yaml(const std::string& text, const std::string& origin, bool with_lines,
                      const std::string& root_path = "") {
  const auto invalid = [&](const YAML::Mark& mark, const std::string& what) {
    std::string where = origin;
    if (mark.line >= 0) {
      where += ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1);
    }
    return UserError(where + ": invalid YAML: " + what);
  };
  // yaml-cpp takes the encoding from the first bytes (YAML 1.2, 5.2: NULs or a byte-order mark
  // make it UTF-16 or UTF-32), so an override value starting "\0\x10" was read as UTF-16 and
  // came back as other text (found by fuzz_override). Config text is UTF-8: no NUL anywhere,
  // and no 0xfe or 0xff among the first bytes (a UTF-16 or UTF-32 byte-order mark; further on,
  // malformed UTF-8 is refused at its key).
  size_t not_utf8 = text.find('\0');
  for (size_t i = 0; i < std::min<size_t>(text.size(), 4); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if ((c == 0xfe || c == 0xff) && i < not_utf8) not_utf8 = i;
  }
  if (not_utf8 != std::string::npos) {
    YAML::Mark mark;
    mark.line = static_cast<int>(std::count(text.begin(), text.begin() + not_utf8, '\n'));
    const size_t line_start = not_utf8 == 0 ? std::string::npos : text.rfind('\n', not_utf8 - 1);
    mark.column =
        static_cast<int>(line_start == std::string::npos ? not_utf8 : not_utf8 - line_start - 1);
    char what[64];
    std::snprintf(what, sizeof what, "expected UTF-8 text, found byte 0x%02x",
                  static_cast<unsigned char>(text[not_utf8]));
    throw invalid(mark, what);
  }
  YAML::Node document;
  DocumentCounter counter;
  try {
    document = YAML::Load(text);
    // yaml-cpp's Load() reads the first document and drops the rest without a word, so a config
    // pasted after a `---` would silently not count: the documents are counted, by a parser asked
    // for two at most, since 0.7's LoadAll() loops forever on some malformed input (a lone ",",
    // jbeder/yaml-cpp#1040; found by fuzz_config).
    std::istringstream stream(text);
    YAML::Parser parser(stream);
    for (int i = 0; i < 2 && parser.HandleNextDocument(counter); ++i) {
    }
  } catch (const YAML::Exception& error) {
    throw invalid(error.mark, error.msg);
  }
  if (counter.documents > 1) {
    // The same malformed input makes the parser report a "document" where no marker is: content
    // it could not place in the first one (",", "]").
    if (!has_document_marker(text, std::max(0, counter.second.line))) {
      throw invalid(counter.second, "content outside the document (a stray ',', ']' or '}'?)");
    }
    const int line = document_marker_line(text, std::max(0, counter.second.line));
    throw UserError(origin + (with_lines ? ":" + std::to_string(line) : std::string()) +
                    ": a second YAML document starts here; a config is one document (remove "
                    "the '---' and merge the keys, or put the rest in its own file)");
  }
  return ConfigBuilder(origin, with_lines).convert(document, root_path);
}

ConfigNode parse_document(const std::string& text, const std::string& origin) {
  ConfigNode root = parse_yaml(text, origin, /*with_lines=*/true);
  if (root.is_null()) {
    root = ConfigNode::map();
    root.set_origin(origin, 0);
  }
  if (!root.is_map()) root.fail("expected a map of keys at the top level, got " + root.describe());
  return root;
}

// ---------------------------------------------------------------------------------------------
// Composition

// Paths in messages: relative to the working directory when below it, absolute otherwise.
std::string display_path(const fs::path& path) {
  std::error_code error;
  fs::path absolute = fs::absolute(path, error).lexically_normal();
  fs::path relative = absolute.lexically_proximate(fs::current_path(error));
  std::string text = relative.string();
  return (text.empty() || text.rfind("..", 0) == 0) ? absolute.string() : text;
}

// efflow's own configs/. A build-tree libefflow_config uses the source tree's, so that edits there
// count without installing; an installed one uses the copy installed beside it, so that an
// install works without (and is not changed by) the tree it was built from. The two are told
// apart by where libefflow_config was loaded from, as the plugin loader does
// (EFFLOW_CORE_BUILD_LIB_DIR is defined for the whole library in core/registry/).
fs::path own_config_dir() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&own_config_dir), &info) == 0 || info.dli_fname == nullptr)
    return EFFLOW_INSTALL_CONFIG_DIR;
  std::error_code error;
  const fs::path lib_dir = fs::weakly_canonical(fs::path(info.dli_fname).parent_path(), error);
  if (lib_dir == fs::weakly_canonical(EFFLOW_CORE_BUILD_LIB_DIR, error))
    return EFFLOW_SOURCE_CONFIG_DIR;
  return (lib_dir / EFFLOW_CONFIG_DIR_FROM_LIBDIR).lexically_normal();
}

std::string read_text_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

class Composer {
 public:
  Composer(const ConfigLoadOptions& options, std::vector<std::string>& sources)
      : options_(options), sources_(sources) {}

  // Config-group choices from the command line (hydra's convention): folder -> entry node
  // naming the file, e.g. "tasks" -> "stack_d1" for `task=stack_d1`. They replace the top-level
  // file's `defaults:` entry in that folder, or are appended when it has none.
  void choose_group(const std::string& folder, ConfigNode entry) {
    groups_[folder] = std::move(entry);
  }

  // The group choices of the whole composition, before anything is merged (hydra's group
  // defaults): every file's `defaults:` entries in a group folder ("tasks/lift_d1") choose that
  // group, a file's choice wins over those of the files it includes, a later entry over an
  // earlier one, and the command line over all. So a user's file with `defaults:
  // [experiments/bullet_state, tasks/lift_d1]` gets bullet_state's obs/state for `${obs}` and
  // its own task in place of bullet_state's.
  void choose_defaults(const fs::path& top, const std::string& display) {
    std::map<std::string, size_t> depth_of;  // group folder -> depth of the choosing file
    std::vector<std::string> visiting;
    std::function<void(const fs::path&, const std::string&, size_t)> scan =
        [&](const fs::path& file, const std::string& shown, size_t depth) {
          std::error_code error;
          const std::string key = fs::weakly_canonical(file, error).string();
          // A cycle is reported by load(), with the files in it.
          if (std::find(visiting.begin(), visiting.end(), key) != visiting.end()) return;
          // Kept for load(), so that every file is read and parsed once (a machine-made config can
          // have hundreds of thousands of keys).
          auto [at, added] = parsed_.try_emplace(key);
          if (added) at->second = parse_document(read_text_file(file), shown);
          const ConfigNode& own = at->second;
          const ConfigNode* defaults = own.find("defaults");
          if (defaults == nullptr || !defaults->is_list()) return;
          visiting.push_back(key);
          for (size_t i = 0; i < defaults->size(); ++i) {
            ConfigNode entry = (*defaults)[i];
            if (!entry.is_scalar()) entry.fail("expected a config file name");
            // Entries named by a choice are resolved once the choices are known.
            if (entry.as_string().find("${") != std::string::npos) continue;
            const std::string folder = group_of(entry.as_string());
            if (!folder.empty()) {
              const auto chosen = groups_.find(folder);
              if (chosen != groups_.end()) entry = group_entry(folder, chosen->second);
              const auto known = depth_of.find(folder);
              if (known == depth_of.end() || depth <= known->second) {
                depth_of[folder] = depth;
                chosen_[folder] = entry.as_string().substr(folder.size() + 1);
              }
            }
            const fs::path found = resolve(entry, entry.as_string(), file);
            scan(found, display_path(found), depth + 1);
          }
          visiting.pop_back();
        };
    scan(top, display, 0);
    for (const auto& [folder, choice] : groups_) chosen_[folder] = choice.as_string();
    for (const auto& [folder, name] : chosen_) {
      for (const char* key : {"task", "policy", "obs"}) {
        if (config_group_folder(key) == folder) choices_[key] = name;
      }
    }
  }

  ConfigNode load(const fs::path& file, const std::string& display) {
    std::error_code error;
    const std::string key = fs::weakly_canonical(file, error).string();
    if (std::find(stack_.begin(), stack_.end(), key) != stack_.end()) {
      std::string cycle;
      for (const std::string& s : stack_display_) cycle += s + " -> ";
      throw UserError(display + ": config files include each other in a cycle: " + cycle + display);
    }
    ConfigNode own;
    if (auto cached = parsed_.find(key); cached != parsed_.end()) {
      own = std::move(cached->second);
      parsed_.erase(cached);
    } else {
      own = parse_document(read_text_file(file), display);
    }
    stack_.push_back(key);
    stack_display_.push_back(display);
    ConfigNode result = ConfigNode::map();
    std::vector<ConfigNode> entries;
    if (const ConfigNode* defaults = own.find("defaults")) {
      if (!defaults->is_list()) {
        defaults->fail("expected a list of config files such as [base/train], got " +
                       defaults->describe());
      }
      for (size_t i = 0; i < defaults->size(); ++i) entries.push_back((*defaults)[i]);
      own.erase("defaults");
    }
    if (stack_.size() == 1) {
      // A command-line choice of a group that no file of the composition names is added last.
      for (const auto& [folder, choice] : groups_) {
        if (!group_named_.count(folder)) entries.push_back(group_entry(folder, choice));
      }
    }
    for (ConfigNode& entry : entries) {
      const std::string folder = group_of(entry.as_string());
      if (!folder.empty()) {
        // One file per group, the composition's choice, where the group is first named.
        if (!loaded_groups_.insert(folder).second) continue;
        const auto cli = groups_.find(folder);
        const auto composed = chosen_.find(folder);
        if (cli != groups_.end()) {
          entry = group_entry(folder, cli->second);
        } else if (composed != chosen_.end()) {
          entry = group_entry(folder, ConfigNode::from_string(composed->second), &entry);
        }
      }
      const std::string name = interpolate_groups(entry);
      fs::path found = resolve(entry, name, file);
      merge_config(result, load(found, display_path(found)));
    }
    stack_.pop_back();
    stack_display_.pop_back();
    merge_config(result, own);
    result.set_origin(display, 0);
    sources_.push_back(display);
    return result;
  }

  fs::path find(const ConfigNode& entry, const fs::path& including) {
    return resolve(entry, entry.as_string(), including);
  }

  // A `defaults:` entry such as "tasks/lift_d1" that names a group's choice: the group's folder
  // ("tasks"); "" for other entries (base/train, ../networks/x, a path).
  std::string group_of(const std::string& name) {
    const size_t slash = name.find('/');
    if (slash == std::string::npos || name.find('/', slash + 1) != std::string::npos) return "";
    const std::string folder = name.substr(0, slash);
    for (const char* key : {"task", "policy", "obs"}) {
      if (config_group_folder(key) == folder) {
        group_named_.insert(folder);
        return folder;
      }
    }
    return "";
  }

 private:
  // The entry "FOLDER/NAME" for a choice, where `at` (else the choice) was written.
  static ConfigNode group_entry(const std::string& folder, const ConfigNode& choice,
                                const ConfigNode* at = nullptr) {
    ConfigNode entry = ConfigNode::from_string(folder + "/" + choice.as_string());
    const ConfigNode& where = at != nullptr && choice.origin().empty() ? *at : choice;
    entry.set_origin(where.origin(), where.line());
    return entry;
  }

  // A defaults entry with `${GROUP}` in it names a file by a group's choice (hydra's
  // interpolation in defaults), e.g. `../networks/equi_${obs}` -> `../networks/equi_image`
  // for `obs=image`: one policy file serves every observation kind.
  std::string interpolate_groups(const ConfigNode& entry) const {
    std::string name = entry.as_string();
    for (size_t open = name.find("${"); open != std::string::npos; open = name.find("${", open)) {
      const size_t close = name.find('}', open);
      if (close == std::string::npos) entry.fail("unclosed ${ in '" + name + "'");
      const std::string key = name.substr(open + 2, close - open - 2);
      if (config_group_folder(key).empty()) {
        entry.fail("'${" + key +
                   "}' is not a config group (expected ${task}, ${policy} or ${obs})");
      }
      auto it = choices_.find(key);
      if (it == choices_.end()) {
        entry.fail("'" + entry.as_string() + "' needs a choice of the config group '" + key +
                   "': give " + key + "=NAME on the command line, or " + config_group_folder(key) +
                   "/NAME in the defaults of the experiment or of a file it includes");
      }
      name.replace(open, close - open + 1, it->second);
      open += it->second.size();
    }
    return name;
  }

  std::vector<fs::path> search_dirs(const fs::path& including) const {
    std::vector<fs::path> dirs = {including.parent_path()};
    std::error_code error;
    for (fs::path dir = fs::absolute(including, error).parent_path(); !dir.empty();
         dir = dir.parent_path()) {
      if (dir.filename() == "configs") {
        dirs.push_back(dir);
        break;
      }
      if (dir == dir.parent_path()) break;
    }
    for (const std::string& dir : options_.search_dirs) dirs.emplace_back(dir);
    if (const char* env = std::getenv("EFFLOW_CONFIG_PATH")) {
      std::stringstream stream(env);
      std::string dir;
      while (std::getline(stream, dir, ':')) {
        if (!dir.empty()) dirs.emplace_back(dir);
      }
    }
    dirs.push_back(own_config_dir());
    // Drop repeats (the including folder is often the configs folder itself).
    std::vector<fs::path> unique;
    std::set<std::string> seen;
    for (const fs::path& dir : dirs) {
      std::string key = fs::weakly_canonical(dir.empty() ? "." : dir, error).string();
      if (seen.insert(key).second) unique.push_back(dir.empty() ? fs::path(".") : dir);
    }
    return unique;
  }

  fs::path resolve(const ConfigNode& entry, const std::string& name, const fs::path& including) {
    fs::path wanted(name);
    std::vector<fs::path> dirs;
    if (wanted.is_absolute()) {
      dirs.push_back("");
    } else if (name.rfind("./", 0) == 0 || name.rfind("../", 0) == 0) {
      dirs.push_back(including.parent_path());
    } else {
      dirs = search_dirs(including);
    }
    std::error_code error;
    for (const fs::path& dir : dirs) {
      for (const std::string& suffix : {std::string(), std::string(".yaml")}) {
        if (!suffix.empty() && wanted.has_extension()) continue;
        fs::path candidate = dir.empty() ? wanted : dir / wanted;
        candidate += suffix;
        if (fs::is_regular_file(candidate, error)) return candidate;
      }
    }
    std::string looked;
    std::vector<std::string> known;
    for (const fs::path& dir : dirs) {
      looked += (looked.empty() ? "" : ", ") + display_path(dir.empty() ? "/" : dir);
      collect_names(dir, known);
    }
    std::string message = "config file '" + name + "' not found (looked in " + looked + ")";
    std::string near = nearest_name(name, known);
    if (near.empty()) near = nearest_name(name + ".yaml", known);
    if (!near.empty()) message += "; did you mean " + near + "?";
    entry.fail(message);
  }

  // Config names below `dir` ("base/train"), for "did you mean"; shallow and bounded so a
  // config in a big folder does not walk it.
  static void collect_names(const fs::path& dir, std::vector<std::string>& names) {
    std::error_code error;
    if (dir.empty() || !fs::is_directory(dir, error)) return;
    fs::recursive_directory_iterator it(dir, fs::directory_options::skip_permission_denied, error);
    for (size_t visited = 0; !error && it != fs::recursive_directory_iterator() && visited < 2000;
         it.increment(error), ++visited) {
      if (it.depth() >= 2) it.disable_recursion_pending();
      if (it->path().extension() == ".yaml") {
        fs::path relative = it->path().lexically_relative(dir);
        names.push_back(relative.replace_extension("").string());
      }
    }
  }

  const ConfigLoadOptions& options_;
  std::vector<std::string>& sources_;
  std::vector<std::string> stack_;
  std::vector<std::string> stack_display_;
  std::map<std::string, ConfigNode> groups_;    // folder -> the command line's choice
  std::map<std::string, std::string> chosen_;   // folder -> the composition's choice
  std::map<std::string, std::string> choices_;  // group key -> chosen name, for ${key}
  std::set<std::string> group_named_;           // folders some defaults entry names
  std::set<std::string> loaded_groups_;         // folders whose choice was merged
  std::map<std::string, ConfigNode> parsed_;    // canonical path -> document, read by the scan
};

// ---------------------------------------------------------------------------------------------
// ConfigNode -> YAML text

void emit(YAML::Emitter& out, const ConfigNode& node) {
  switch (node.kind()) {
    case ConfigNode::Kind::kNull:
      out << YAML::Null;
      break;
    case ConfigNode::Kind::kBool:
    case ConfigNode::Kind::kInt:
    case ConfigNode::Kind::kDouble:
      out << node.text();
      break;
    case ConfigNode::Kind::kString:
      if (needs_quotes(node.text())) out << YAML::DoubleQuoted;
      out << node.text();
      break;
    case ConfigNode::Kind::kList: {
      bool all_scalars = true;
      for (size_t i = 0; i < node.size(); ++i) {
        if (node[i].is_map() || node[i].is_list()) all_scalars = false;
      }
      if (all_scalars) out << YAML::Flow;
      out << YAML::BeginSeq;
      for (size_t i = 0; i < node.size(); ++i) emit(out, node[i]);
      out << YAML::EndSeq;
      break;
    }
    case ConfigNode::Kind::kMap:
      if (node.size() == 0) out << YAML::Flow;
      out << YAML::BeginMap;
      for (size_t i = 0; i < node.size(); ++i) {
        out << YAML::Key;
        if (needs_quotes(node.key(i))) out << YAML::DoubleQuoted;
        out << node.key(i) << YAML::Value;
        emit(out, node[i]);
      }
      out << YAML::EndMap;
      break;
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// merge, Config

void merge_config(ConfigNode& base, const ConfigNode& over) {
  const ConfigNode* base_type = base.is_map() ? base.find("type") : nullptr;
  const ConfigNode* over_type = over.is_map() ? over.find("type") : nullptr;
  // A map with another `type:` is another plugin: its parameters are not the old plugin's.
  if (!base.is_map() || !over.is_map() ||
      (base_type && over_type && !base_type->same_value(*over_type))) {
    base.replace_keeping_path(over);
    return;
  }
  for (size_t i = 0; i < over.size(); ++i) {
    ConfigNode* existing = base.mutable_find(over.key(i));
    if (existing != nullptr && existing->is_map() && over[i].is_map()) {
      merge_config(*existing, over[i]);
    } else {
      base.set(over.key(i), over[i]);
    }
  }
  base.set_origin(over.origin(), over.line());
}

std::string config_group_folder(const std::string& key) {
  static const std::map<std::string, std::string> groups = {
      {"task", "tasks"}, {"policy", "policies"}, {"obs", "obs"}};
  auto it = groups.find(key);
  return it == groups.end() ? "" : it->second;
}

std::string find_config_file(const ConfigNode& name, const std::string& including_file,
                             const ConfigLoadOptions& options) {
  std::vector<std::string> sources;
  Composer composer(options, sources);
  return composer.find(name, including_file).string();
}

Config Config::load(const std::string& path, const std::vector<std::string>& overrides,
                    const ConfigLoadOptions& options) {
  std::error_code error;
  if (!fs::is_regular_file(path, error)) {
    throw UserError(path + ": config file not found" +
                    (fs::exists(path, error) ? " (it is not a regular file)" : ""));
  }
  Config config;
  Composer composer(options, config.sources_);
  std::vector<std::string> values;
  for (const std::string& assignment : overrides) {
    const size_t equals = assignment.find('=');
    const std::string key = assignment.substr(0, equals);
    const std::string value = equals == std::string::npos ? "" : assignment.substr(equals + 1);
    const std::string folder = config_group_folder(key);
    const bool bare_name = !value.empty() && std::all_of(value.begin(), value.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
    });
    if (!folder.empty() && bare_name) {
      ConfigNode entry = ConfigNode::from_string(value);
      entry.set_origin("command line override '" + assignment + "'", 0);
      composer.choose_group(folder, std::move(entry));
    } else {
      values.push_back(assignment);
    }
  }
  composer.choose_defaults(path, path);
  config.root_ = composer.load(path, path);
  for (const std::string& assignment : values) config.apply_override(assignment);
  return config;
}

Config Config::parse(const std::string& yaml_text, const std::string& origin) {
  Config config;
  config.root_ = parse_document(yaml_text, origin);
  config.sources_.push_back(origin);
  return config;
}

const ConfigNode& Config::at(const std::string& dotted) const {
  const ConfigNode* node = &root_;
  std::stringstream stream(dotted);
  std::string part;
  while (std::getline(stream, part, '.')) node = &node->at(part);
  return *node;
}

void Config::apply_override(const std::string& assignment) {
  const std::string origin = "command line override '" + escaped_controls(assignment) + "'";
  const size_t equals = assignment.find('=');
  if (equals == std::string::npos || equals == 0) {
    throw UserError(origin + ": expected KEY=VALUE (e.g. train.steps=2000)");
  }
  const std::string dotted = assignment.substr(0, equals);
  std::vector<std::string> parts;
  std::stringstream stream(dotted);
  for (std::string part; std::getline(stream, part, '.');) parts.push_back(part);
  if (dotted.back() == '.') parts.push_back("");
  for (const std::string& part : parts) {
    if (part.empty()) throw UserError(origin + ": empty part in key path '" + dotted + "'");
    if (const std::string problem = key_problem(part); !problem.empty())
      throw UserError(origin + ": key '" + escaped_key(part) + "': " + problem);
    if (part.find_first_of("[]") != std::string::npos) {
      throw UserError(origin + ": list items cannot be set one by one; set the whole list (" +
                      dotted.substr(0, dotted.find('[')) + "=[...])");
    }
  }
  ConfigNode value =
      parse_yaml(assignment.substr(equals + 1), origin, /*with_lines=*/false, dotted);

  ConfigNode* node = &root_;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    ConfigNode* child = node->mutable_find(parts[i]);
    if (child == nullptr || child->is_null()) {
      ConfigNode fresh = ConfigNode::map();
      fresh.set_origin(origin, 0);
      child = &node->set(parts[i], fresh);
    } else if (!child->is_map()) {
      throw UserError(origin + ": " + child->path() + " is " + child->describe() +
                      ", not a map, so it has no key '" + parts[i + 1] + "' (set by " +
                      child->where() + ")");
    }
    node = child;
  }
  const std::string& last = parts.back();
  ConfigNode* existing = node->mutable_find(last);
  if (existing != nullptr && existing->is_map() && value.is_map()) {
    merge_config(*existing, value);
  } else {
    node->set(last, value);
  }
  sources_.push_back(origin);
}

std::string config_node_to_yaml(const ConfigNode& node) {
  YAML::Emitter out;
  out.SetIndent(2);
  emit(out, node);
  std::string text = out.c_str();
  return text.empty() || text.back() == '\n' ? text : text + "\n";
}

std::string Config::to_yaml(const std::vector<std::string>& header) const {
  std::string text;
  for (const std::string& line : header) text += "# " + line + "\n";
  return text + config_node_to_yaml(root_);
}

void Config::save(const std::string& path, const std::vector<std::string>& header) const {
  write_file_atomically(path, to_yaml(header));
}

}  // namespace efflow
