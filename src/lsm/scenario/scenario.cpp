#include "lsm/scenario/scenario.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <toml++/toml.h>
#include <unistd.h>
#include <utility>

#include "lsm/scenario/schema.hpp"

namespace lsm {
namespace {

template <typename... Args>
[[noreturn]] void fail(fmt::format_string<Args...> format, Args&&... args) {
  throw ScenarioError(fmt::format(format, std::forward<Args>(args)...));
}

std::string join_path(std::string_view prefix, std::string_view name) {
  return prefix.empty() ? std::string(name) : fmt::format("{}.{}", prefix, name);
}

std::string_view type_name(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table: return "table";
    case toml::node_type::array: return "array";
    case toml::node_type::string: return "string";
    case toml::node_type::integer: return "integer";
    case toml::node_type::floating_point: return "float";
    case toml::node_type::boolean: return "bool";
    case toml::node_type::date: return "date";
    case toml::node_type::time: return "time";
    case toml::node_type::date_time: return "date-time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

// ---- schema lookups ----------------------------------------------------------------------------

bool schema_has_prefix(std::string_view prefix) {
  return std::ranges::any_of(scenario_schema(), [&](const KeyDef& k) { return k.path.starts_with(prefix); });
}
// "time", "bond": a [table] of keys.
bool is_table_section(std::string_view path) { return !path.empty() && schema_has_prefix(join_path(path, "")); }
// "particle", "bond.pair": an [[array of tables]]; its keys are "particle[].x".
bool is_array_section(std::string_view path) { return schema_has_prefix(fmt::format("{}[].", path)); }

// Sections in schema order: "", "lattice", "particle[]", "bond", "bond.pair[]", ...
std::vector<std::string_view> schema_sections() {
  std::vector<std::string_view> sections;
  for (const KeyDef& key : scenario_schema())
    if (std::ranges::find(sections, key.section()) == sections.end()) sections.push_back(key.section());
  return sections;
}

// Optimal-string-alignment distance: edits, with a swap of neighbours counting as one.
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i)
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

// `schema_path` is the unknown key in schema form ("particle[].rdius"); `where` is how it is shown.
std::string unknown_key_message(std::string_view schema_path, std::string_view where) {
  for (std::string_view section : schema_sections()) {
    const bool array = section.ends_with("[]");
    if (array) section.remove_suffix(2);
    if (!section.empty() && section == schema_path)  // a table (or array of tables) given a value
      return fmt::format("'{}' is a {}, not a value: give one of its keys, e.g. {}.<key>", where,
                         array ? "list of tables ([[" + std::string(section) + "]])" : "table ([" + std::string(section) + "])",
                         where);
  }
  std::vector<std::string> candidates;
  for (const KeyDef& key : scenario_schema()) candidates.push_back(key.path);
  for (std::string_view section : schema_sections()) {
    if (section.ends_with("[]")) section.remove_suffix(2);
    if (!section.empty()) candidates.emplace_back(section);
  }
  std::string best;
  // A key cut short (plate[].ramp for plate[].ramp_time) is the key it begins, before any near one.
  const auto dot = schema_path.rfind('.');
  if (schema_path.size() - (dot == std::string_view::npos ? 0 : dot + 1) >= 3)
    for (const std::string& candidate : candidates)
      if (candidate.size() > schema_path.size() && candidate.starts_with(schema_path) &&
          (best.empty() || candidate.size() < best.size()))
        best = candidate;
  if (!best.empty()) return fmt::format("unknown key '{}' (did you mean '{}'?)", where, best);
  std::size_t best_distance = std::max<std::size_t>(1, std::min<std::size_t>(3, schema_path.size() / 4)) + 1;
  for (const std::string& candidate : candidates) {
    const std::size_t d = edit_distance(schema_path, candidate);
    if (d < best_distance) best_distance = d, best = candidate;
  }
  if (best.empty()) return fmt::format("unknown key '{}'", where);
  return fmt::format("unknown key '{}' (did you mean '{}'?)", where, best);
}

// ---- validation of one value -------------------------------------------------------------------

std::string describe_value(double v) { return fmt::format("{}", v); }
std::string describe_value(std::int64_t v) { return fmt::format("{}", v); }

void check_range(const KeyDef& key, double value, std::string_view where, const std::string& shown) {
  const bool above_min = !key.min || (key.min->inclusive ? value >= key.min->value : value > key.min->value);
  const bool below_max = !key.max || (key.max->inclusive ? value <= key.max->value : value < key.max->value);
  if (!above_min || !below_max) fail("{}: must be {}, got {}", where, describe_allowed(key), shown);
}

double as_double(const toml::node& node) {
  return node.is_integer() ? static_cast<double>(node.as_integer()->get()) : node.as_floating_point()->get();
}

void check_number(const KeyDef& key, const toml::node& node, std::string_view where) {
  if (!node.is_number()) fail("{}: expected float, got {}", where, type_name(node));
  const double value = as_double(node);
  if (!std::isfinite(value)) fail("{}: must be a finite number, got {}", where, value);
  check_range(key, value, where, describe_value(value));
}

void check_value(const KeyDef& key, const toml::node& node, std::string_view where) {
  switch (key.type) {
    case KeyType::integer: {
      if (!node.is_integer()) fail("{}: expected integer, got {}", where, type_name(node));
      const std::int64_t value = node.as_integer()->get();
      check_range(key, static_cast<double>(value), where, describe_value(value));
      return;
    }
    case KeyType::floating: check_number(key, node, where); return;
    case KeyType::string:
      if (!node.is_string()) fail("{}: expected string, got {}", where, type_name(node));
      return;
    case KeyType::boolean:
      if (!node.is_boolean()) fail("{}: expected bool, got {}", where, type_name(node));
      return;
    case KeyType::choice: {
      if (!node.is_string()) fail("{}: expected string, got {}", where, type_name(node));
      const std::string& value = node.as_string()->get();
      if (std::ranges::find(key.choices, value) == key.choices.end())
        fail("{}: must be {}, got \"{}\"", where, describe_allowed(key), value);
      return;
    }
    case KeyType::float_array: {
      const toml::array* values = node.as_array();
      if (!values) fail("{}: expected array of {} floats, got {}", where, key.length, type_name(node));
      if (values->size() != key.length)
        fail("{}: expected array of {} floats, got {} values", where, key.length, values->size());
      for (std::size_t i = 0; i < values->size(); ++i)
        check_number(key, (*values)[i], fmt::format("{}[{}]", where, i));
      return;
    }
  }
}

// ---- validation of the tree --------------------------------------------------------------------

// `schema_prefix` names the table in schema form ("", "time", "particle[]"); `where` as shown to
// the user ("", "time", "particle[3]").
void validate_table(const toml::table& table, const std::string& schema_prefix, const std::string& where) {
  for (auto&& [name, node] : table) {
    const std::string schema_path = join_path(schema_prefix, name.str());
    const std::string node_where = join_path(where, name.str());
    // A quoted key such as "time.dt" = 1 must not pass for the dotted path.
    if (name.str().find_first_of(".[]") != std::string::npos)
      fail("unknown key '{}' (a quoted key; write a dotted path without quotes)",
           join_path(where, fmt::format("\"{}\"", name.str())));
    if (const KeyDef* key = find_key(schema_path)) {
      check_value(*key, node, node_where);
    } else if (is_table_section(schema_path)) {
      const toml::table* sub = node.as_table();
      if (!sub) fail("{}: expected table, got {}", node_where, type_name(node));
      validate_table(*sub, schema_path, node_where);
    } else if (is_array_section(schema_path)) {
      const toml::array* entries = node.as_array();
      if (!entries) fail("{}: expected array of tables ([[{}]]), got {}", node_where, node_where, type_name(node));
      for (std::size_t i = 0; i < entries->size(); ++i) {
        const std::string entry_where = fmt::format("{}[{}]", node_where, i);
        const toml::table* entry = (*entries)[i].as_table();
        if (!entry) fail("{}: expected table, got {}", entry_where, type_name((*entries)[i]));
        validate_table(*entry, schema_path + "[]", entry_where);
      }
    } else {
      if (schema_path == "prescribed") fail("unknown key 'prescribed' ([[prescribed]] is now [[plate]])");
      fail("{}", unknown_key_message(schema_path, node_where));
    }
  }
  for (const KeyDef& key : scenario_schema())
    if (key.presence == Presence::required && key.section() == schema_prefix && !table.contains(key.name()))
      fail("{}: required key missing", join_path(where, key.name()));
}

// Tables that exist only when the scenario gives them (the others are always filled with defaults).
bool is_optional_table(std::string_view section) {
  return section == "lattice" || section == "fault" || section == "packing" || section == "import" || section == "grains";
}

void validate_document(const toml::table& doc) {
  validate_table(doc, "", "");
  // Required keys of tables that are absent altogether (keys inside arrays are checked per entry;
  // optional tables such as [packing] only when given).
  for (const KeyDef& key : scenario_schema())
    if (key.presence == Presence::required && key.path.find("[]") == std::string::npos &&
        !doc.at_path(key.path) && !is_optional_table(key.section()))
      fail("{}: required key missing", key.path);
}

// ---- overrides ---------------------------------------------------------------------------------

std::string trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t");
  return std::string(s.substr(first, last - first + 1));
}

// The table at dotted `section` inside `root`, created if absent.
toml::table& table_at(toml::table& root, std::string_view section, std::string_view context) {
  toml::table* table = &root;
  while (!section.empty()) {
    const auto dot = section.find('.');
    const std::string part(section.substr(0, dot));
    section = dot == std::string_view::npos ? std::string_view{} : section.substr(dot + 1);
    if (!table->contains(part)) table->insert(part, toml::table{});
    table = table->get(part)->as_table();
    if (!table) fail("{}: '{}' is not a table", context, part);
  }
  return *table;
}

// The table an override's key lives in: `section` of the schema path, each "name[N]" in `given`
// (stage[1].steps) the N-th entry of the scenario's [[name]] array, which must exist.
toml::table& override_table(toml::table& doc, std::string_view given, std::string_view context) {
  const auto last_dot = given.rfind('.');
  if (last_dot == std::string_view::npos) return doc;
  std::string_view section = given.substr(0, last_dot);
  toml::table* table = &doc;
  std::string walked;
  while (!section.empty()) {
    const auto dot = section.find('.');
    std::string part(section.substr(0, dot));
    section = dot == std::string_view::npos ? std::string_view{} : section.substr(dot + 1);
    const auto open = part.find('[');
    if (open == std::string::npos) {
      walked += (walked.empty() ? "" : ".") + part;
      if (!table->contains(part)) table->insert(part, toml::table{});
      table = table->get(part)->as_table();
      if (!table) fail("{}: '{}' is not a table", context, walked);
      continue;
    }
    const std::string name = part.substr(0, open);
    std::size_t index = 0;
    try {
      index = std::stoul(part.substr(open + 1));
    } catch (const std::exception&) {  // (past the range of an index)
      fail("{}: index '{}' of {} is too large", context, part.substr(open + 1, part.size() - open - 2), name);
    }
    walked += (walked.empty() ? "" : ".") + name;
    toml::array* entries = table->get(name) ? table->get(name)->as_array() : nullptr;
    const std::size_t count = entries ? entries->size() : 0;
    if (index >= count)
      fail("{}: the scenario has {} [[{}]] {} (numbered from 0)", context, count, walked, count == 1 ? "entry" : "entries");
    table = (*entries)[index].as_table();
    if (!table) fail("{}: {}[{}] is not a table", context, walked, index);
    walked += fmt::format("[{}]", index);
  }
  return *table;
}

void apply_override(toml::table& doc, std::string_view text) {
  const auto eq = text.find('=');
  if (eq == std::string_view::npos) fail("override '{}': expected section.key=value", text);
  const std::string path = trim(text.substr(0, eq));
  const std::string value_text = trim(text.substr(eq + 1));
  // An entry of an array of tables is named by its index, stage[1].steps; its schema path is stage[].steps.
  static const std::regex entry(R"(\[([0-9]+)\])"), unnamed(R"(\[\])");
  const std::string schema_path = std::regex_replace(path, entry, "[]");
  const KeyDef* key = find_key(schema_path);
  if (!key) fail("override '{}': {}", text, std::regex_replace(unknown_key_message(schema_path, path), unnamed, "[0]"));
  if (schema_path == path && key->path.find("[]") != std::string::npos)
    fail("override '{}': '{}' is inside an array of tables: name the entry, {}", text, path,
         std::regex_replace(path, unnamed, "[0]"));

  std::optional<toml::table> parsed;
  try {
    parsed = toml::parse("value = " + value_text);
  } catch (const toml::parse_error&) {
    // Not TOML: fine for a string key (a bare word), an error otherwise.
  }
  const toml::node* value = parsed ? parsed->get("value") : nullptr;
  const bool wants_string = key->type == KeyType::string || key->type == KeyType::choice;

  toml::table& target = override_table(doc, path, fmt::format("override '{}'", text));
  const std::string name(key->name());
  if (wants_string && !(value && value->is_string()))
    target.insert_or_assign(name, value_text);
  else if (!value)
    fail("override '{}': {}: '{}' is not a TOML value", text, path, value_text);
  else
    value->visit([&](const auto& v) { target.insert_or_assign(name, v); });
}

// ---- resolution: every key present, in its canonical type --------------------------------------

// Copies `node` into `target` as the key's canonical type (an integer given for a float becomes a float).
void put(toml::table& target, const KeyDef& key, const toml::node& node) {
  const std::string name(key.name());
  switch (key.type) {
    case KeyType::integer: target.insert_or_assign(name, node.as_integer()->get()); return;
    case KeyType::floating: target.insert_or_assign(name, as_double(node)); return;
    case KeyType::string:
    case KeyType::choice: target.insert_or_assign(name, node.as_string()->get()); return;
    case KeyType::boolean: target.insert_or_assign(name, node.as_boolean()->get()); return;
    case KeyType::float_array: {
      toml::array values;
      for (const toml::node& element : *node.as_array()) values.push_back(as_double(element));
      target.insert_or_assign(name, std::move(values));
      return;
    }
  }
}

// The schema default as a TOML value; a malformed default is a bug in schema.cpp, caught by any test.
toml::table parse_default(const KeyDef& key) {
  toml::table parsed;
  try {
    parsed = toml::parse("value = " + key.default_text);
  } catch (const toml::parse_error&) {
    fail("schema: default '{}' of {} is not TOML", key.default_text, key.path);
  }
  check_value(key, *parsed.get("value"), fmt::format("schema default of {}", key.path));
  return parsed;
}

// Fills `target` with every key of `section`: the value in `given` if there, else the default.
void fill_section(toml::table& target, const toml::table* given, std::string_view section) {
  for (const KeyDef& key : scenario_schema()) {
    if (key.section() != section) continue;
    if (const toml::node* node = given ? given->get(key.name()) : nullptr)
      put(target, key, *node);
    else if (key.presence == Presence::defaulted)
      put(target, key, *parse_default(key).get("value"));
  }
}

// The array sections directly inside the entries of `section` ("stage[]" -> "stage[].load[]").
std::vector<std::string_view> nested_lists(std::string_view section) {
  std::vector<std::string_view> out;
  for (std::string_view s : schema_sections())
    if (s.size() > section.size() + 3 && s.starts_with(section) && s[section.size()] == '.' && s.ends_with("[]") &&
        s.substr(section.size() + 1, s.size() - section.size() - 3).find('.') == std::string_view::npos)
      out.push_back(s);
  return out;
}

// One entry of an array of tables, its nested arrays included.
toml::table fill_entry(const toml::table* given, std::string_view section) {
  toml::table t;
  fill_section(t, given, section);
  for (std::string_view nested : nested_lists(section)) {
    const std::string name(nested.substr(section.size() + 1, nested.size() - section.size() - 3));
    const toml::array* entries = given ? (*given)[name].as_array() : nullptr;
    if (!entries || entries->empty()) continue;
    toml::array filled;
    for (const toml::node& entry : *entries) filled.push_back(fill_entry(entry.as_table(), nested));
    t.insert_or_assign(name, std::move(filled));
  }
  return t;
}

toml::table resolve(const toml::table& doc, std::string_view default_name) {
  toml::table resolved;
  for (std::string_view section : schema_sections()) {
    if (section.find("[].") != std::string_view::npos) continue;  // filled with their parent entry
    if (section.ends_with("[]")) {
      const std::string_view list_path = section.substr(0, section.size() - 2);
      const toml::array* entries = doc.at_path(list_path).as_array();
      if (!entries || entries->empty()) continue;
      toml::array filled;
      for (const toml::node& entry : *entries) filled.push_back(fill_entry(entry.as_table(), section));
      const auto dot = list_path.rfind('.');
      toml::table& parent = dot == std::string_view::npos ? resolved : table_at(resolved, list_path.substr(0, dot), "");
      parent.insert_or_assign(dot == std::string_view::npos ? list_path : list_path.substr(dot + 1), std::move(filled));
    } else {
      // A lattice and a fault exist only when asked for; every other table is always filled.
      if (is_optional_table(section) && !doc.contains(section)) continue;
      const toml::table* given = section.empty() ? &doc : doc.at_path(section).as_table();
      fill_section(section.empty() ? resolved : table_at(resolved, section, ""), given, section);
    }
  }
  if (!resolved.contains("name")) resolved.insert("name", std::string(default_name));
  return resolved;
}

// ---- resolved tree -> Config -------------------------------------------------------------------

double number_of(const toml::table& t, std::string_view key) { return *t[key].value<double>(); }
std::int64_t integer_of(const toml::table& t, std::string_view key) { return *t[key].value<std::int64_t>(); }
std::string text_of(const toml::table& t, std::string_view key) { return *t[key].value<std::string>(); }
std::optional<double> maybe_number_of(const toml::table& t, std::string_view key) {
  return t[key].value<double>();
}
template <std::size_t N>
std::array<double, N> numbers_of(const toml::table& t, std::string_view key);
template <std::size_t N>
std::optional<std::array<double, N>> maybe_numbers_of(const toml::table& t, std::string_view key) {
  if (!t.contains(key)) return std::nullopt;
  return numbers_of<N>(t, key);
}
template <std::size_t N>
std::array<double, N> numbers_of(const toml::table& t, std::string_view key) {
  std::array<double, N> out{};
  const toml::array& values = *t[key].as_array();
  for (std::size_t i = 0; i < N; ++i) out[i] = *values[i].value<double>();
  return out;
}
Boundary boundary_of(const toml::table& t, std::string_view key) {
  return text_of(t, key) == "periodic" ? Boundary::periodic : Boundary::free;
}
const toml::table& section_of(const toml::table& root, std::string_view section) {
  return *root.at_path(section).as_table();
}
template <typename F>
void for_each_entry(const toml::table& root, std::string_view list_path, F&& f) {
  if (const toml::array* entries = root.at_path(list_path).as_array())
    for (const toml::node& entry : *entries) f(*entry.as_table());
}

// The memory a run may use: the machine's, or less where a control group caps it (a container,
// a batch job): this process's own group from /proc/self/cgroup and each one above it, cgroup v2
// memory.max or v1 memory.limit_in_bytes ("max" or a huge value: no cap).
double usable_memory() {
  double memory = static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGE_SIZE));
  auto cap = [&](const std::filesystem::path& file) {
    std::ifstream in(file);
    double limit = 0;
    if (in >> limit && limit > 0 && (memory <= 0 || limit < memory)) memory = limit;
  };
  std::ifstream groups("/proc/self/cgroup");
  for (std::string line; std::getline(groups, line);) {
    const auto a = line.find(':'), b = a == std::string::npos ? a : line.find(':', a + 1);
    if (b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1);
    std::filesystem::path group = line.substr(b + 1);
    const bool v2 = controllers.empty(), v1 = controllers.find("memory") != std::string::npos;
    if (!v2 && !v1) continue;
    const std::filesystem::path root = v2 ? "/sys/fs/cgroup" : "/sys/fs/cgroup/memory";
    const char* name = v2 ? "memory.max" : "memory.limit_in_bytes";
    for (;; group = group.parent_path()) {
      cap(root / group.relative_path() / name);
      if (group == group.parent_path() || group.empty()) break;
    }
  }
  return memory;
}

Config to_config(const toml::table& r) {
  Config c;
  c.name = text_of(r, "name");
  c.seed = static_cast<std::uint64_t>(integer_of(r, "seed"));
  c.model = text_of(r, "model");

  if (const toml::table* lat = r["lattice"].as_table()) {
    LatticeConfig& l = c.lattice.emplace();
    l.nx = static_cast<int>(integer_of(*lat, "nx"));
    l.ny = static_cast<int>(integer_of(*lat, "ny"));
    l.spacing = number_of(*lat, "spacing");
    l.region = maybe_numbers_of<4>(*lat, "region");
    // Refused here in one line rather than by an allocation failing (or swapping) as the lattice is
    // made: its sites, nx x ny or (lattice.region) the region's area over a site's, sqrt(3)/2 r^2.
    const auto& g = l.region;
    const double sites = g ? std::abs((*g)[2] - (*g)[0]) * std::abs((*g)[3] - (*g)[1]) / (0.5 * std::sqrt(3.0) * l.spacing * l.spacing)
                           : static_cast<double>(l.nx) * static_cast<double>(l.ny);
    const std::string what = g ? std::string("lattice.region") : fmt::format("lattice: nx x ny = {} x {}", l.nx, l.ny);
    if (sites > 2147483647.0)
      fail("{}: {:.4g} particles, more than the 2,147,483,647 that 32-bit ids name", what, sites);
    const double memory = usable_memory();
    if (memory > 0 && sites * lattice_peak_bytes > memory)
      fail("{}: {:.4g} particles need about {:.3g} GB at the peak ({:.0f} bytes a particle while the lattice is made), "
           "more than this machine's {:.3g} GB", what, sites, sites * lattice_peak_bytes / 1e9, lattice_peak_bytes, memory / 1e9);
    l.angle_deg = number_of(*lat, "angle");
    l.mass = number_of(*lat, "mass");
    l.origin = numbers_of<2>(*lat, "origin");
  }
  if (const toml::table* t = r["packing"].as_table()) {
    PackingConfig& k = c.packing.emplace();
    k.type = text_of(*t, "type");
    k.region = numbers_of<4>(*t, "region");
    k.radius = numbers_of<2>(*t, "radius");
    k.distribution = text_of(*t, "distribution");
    k.solid_fraction = number_of(*t, "solid_fraction");
    k.overlap = number_of(*t, "overlap");
    k.bond_gap = number_of(*t, "bond_gap");
    k.coordination = number_of(*t, "coordination");
    k.mass = number_of(*t, "mass");
    k.max_iterations = integer_of(*t, "max_iterations");
    k.angle_deg = maybe_number_of(*t, "angle");
  }
  if (const toml::table* t = r["import"].as_table()) {
    ImportConfig& k = c.imported.emplace();
    k.file = text_of(*t, "file");
    const std::string ext = std::filesystem::path(k.file).extension().string();
    k.format = t->contains("format") ? text_of(*t, "format") : ext == ".geo" ? "esys" : ext == ".csv" ? "csv" : "";
    k.mass = number_of(*t, "mass");
    k.bond_gap = maybe_number_of(*t, "bond_gap");
  }
  for_each_entry(r, "particle", [&](const toml::table& t) {
    c.particles.push_back({.x = number_of(t, "x"), .y = number_of(t, "y"), .vx = number_of(t, "vx"),
                           .vy = number_of(t, "vy"), .radius = number_of(t, "radius"),
                           .mass = number_of(t, "mass"),
                           .tags = static_cast<std::uint32_t>(integer_of(t, "tags"))});
  });
  for_each_entry(r, "bond.pair", [&](const toml::table& t) {
    c.bonds.push_back({.i = integer_of(t, "i"), .j = integer_of(t, "j"), .k = maybe_number_of(t, "k"),
                       .eps_c = maybe_number_of(t, "eps_c")});
  });

  if (const toml::table* f = r["fault"].as_table()) {
    FaultConfig& fault = c.fault.emplace();
    fault.y0 = maybe_number_of(*f, "y0");
    const std::string profile = text_of(*f, "profile");
    fault.profile = profile == "sinusoids"     ? FaultProfileKind::sinusoids
                    : profile == "self-affine" ? FaultProfileKind::self_affine
                                               : FaultProfileKind::flat;
    fault.hurst = number_of(*f, "hurst");
    fault.rms = number_of(*f, "rms");
    fault.min_wavelength = number_of(*f, "min_wavelength");
    fault.max_wavelength = maybe_number_of(*f, "max_wavelength");
    fault.gouge_thickness = number_of(*f, "gouge_thickness");
    for_each_entry(r, "fault.mode", [&](const toml::table& t) {
      fault.modes.push_back({.amplitude = number_of(t, "amplitude"),
                             .wavelength = number_of(t, "wavelength"),
                             .phase_deg = number_of(t, "phase")});
    });
  }

  if (const toml::table* g = r["grains"].as_table()) {
    GrainConfig& grains = c.grains.emplace();
    const std::string law = text_of(*g, "distribution");
    grains.distribution = law == "uniform"    ? GrainSizeLaw::uniform
                          : law == "powerlaw" ? GrainSizeLaw::powerlaw
                                              : GrainSizeLaw::lognormal;
    grains.median = number_of(*g, "median");
    grains.sigma = number_of(*g, "sigma");
    grains.exponent = number_of(*g, "exponent");
    grains.min_size = integer_of(*g, "min_size");
    grains.max_size = integer_of(*g, "max_size");
    grains.aspect_max = number_of(*g, "aspect_max");
    grains.fill = text_of(*g, "fill") == "gouge" ? GrainFill::gouge : GrainFill::block;
    grains.region = maybe_numbers_of<4>(*g, "region");
    grains.intra_k = maybe_number_of(*g, "intra_k");
    grains.intra_eps_c = maybe_number_of(*g, "intra_eps_c");
    grains.inter_k = maybe_number_of(*g, "inter_k");
    grains.inter_eps_c = maybe_number_of(*g, "inter_eps_c");
    grains.bonded_between = *(*g)["bonded_between"].value<bool>();
  }

  const toml::table& boundary = section_of(r, "boundary");
  c.boundary_x = boundary_of(boundary, "x");
  c.boundary_y = boundary_of(boundary, "y");
  if (boundary.contains("box")) c.box = numbers_of<4>(boundary, "box");

  const toml::table& bond = section_of(r, "bond");
  c.bond_k = number_of(bond, "k");
  c.bond_eps_c = maybe_number_of(bond, "eps_c").value_or(unbreakable);
  c.lattice_bonds = *bond["lattice"].value<bool>();
  c.bond_weibull_shape = maybe_number_of(bond, "weibull_shape");
  c.contact_k = number_of(section_of(r, "contact"), "k");
  const toml::table& friction = section_of(r, "friction");
  c.mu_s = maybe_number_of(friction, "mu_s").value_or(number_of(friction, "mu"));
  c.mu_d = maybe_number_of(friction, "mu_d").value_or(number_of(friction, "mu"));
  c.friction_tolerance = number_of(friction, "tolerance");
  c.friction_max_sweeps = integer_of(friction, "max_sweeps");
  c.friction_polish_max = integer_of(friction, "polish_max");
  c.friction_relaxation = number_of(friction, "relaxation");
  c.friction_relaxation_after = integer_of(friction, "relaxation_after");
  c.friction_replicate_at_most = integer_of(friction, "mpi_replicate_at_most");
  {
    const toml::table& dem = section_of(r, "dem");
    c.dem.on = c.model == "dem";
    c.dem.kn = number_of(dem, "kn");
    c.dem.ks = number_of(dem, "ks");
    c.dem.mu = maybe_number_of(dem, "mu").value_or(c.mu_d);
    c.dem.bending = number_of(dem, "bending");
    c.dem.tensile = maybe_number_of(dem, "tensile").value_or(unbreakable);
    c.dem.shear = maybe_number_of(dem, "shear").value_or(c.dem.tensile);
  }
  for_each_entry(r, "wall", [&](const toml::table& t) {
    c.walls.push_back({.name = text_of(t, "name"), .point = numbers_of<2>(t, "point"),
                       .normal = numbers_of<2>(t, "normal"), .velocity = numbers_of<2>(t, "velocity"),
                       .k = maybe_number_of(t, "k"), .mu_s = maybe_number_of(t, "mu_s"),
                       .mu_d = maybe_number_of(t, "mu_d"), .pressure = maybe_number_of(t, "pressure"),
                       .length = maybe_number_of(t, "length"), .mass = maybe_number_of(t, "mass"),
                       .damping = number_of(t, "damping")});
  });
  c.viscosity = number_of(section_of(r, "viscosity"), "nu");
  c.gravity = numbers_of<2>(section_of(r, "gravity"), "g");

  const toml::table& time = section_of(r, "time");
  c.dt = number_of(time, "dt");
  c.steps = integer_of(time, "steps");
  c.adaptive = *time["adaptive"].value<bool>();
  c.dt_alpha = number_of(time, "alpha");
  c.dt_min = number_of(time, "dt_min");
  c.refine_fraction = number_of(time, "refine_fraction");
  c.initial_velocity_rms = number_of(section_of(r, "initial"), "velocity_rms");
  c.cell_strain = numbers_of<3>(section_of(r, "cell"), "strain");
  c.cell_strain_rate = numbers_of<3>(section_of(r, "cell"), "strain_rate");

  for_each_entry(r, "plate", [&](const toml::table& t) {
    c.plates.push_back({.name = text_of(t, "name"), .region = numbers_of<4>(t, "region"),
                        .velocity = numbers_of<2>(t, "velocity"), .ramp_time = number_of(t, "ramp_time"),
                        .pressure = maybe_number_of(t, "pressure"),
                        .normal = maybe_numbers_of<2>(t, "normal"), .length = maybe_number_of(t, "length"),
                        .mass = maybe_number_of(t, "mass"), .damping = number_of(t, "damping")});
  });
  for_each_entry(r, "stage", [&](const toml::table& t) {
    StageSpec st;
    st.name = text_of(t, "name");
    st.steps = integer_of(t, "steps");
    const std::string until = text_of(t, "until");
    st.until = until == "settled" ? StageEnd::settled : until == "displacement" ? StageEnd::displacement : StageEnd::steps;
    st.settle_speed = number_of(t, "settle_speed");
    st.plate = t["plate"].value<std::string>().value_or("");
    st.displacement = maybe_number_of(t, "displacement").value_or(0.0);
    st.viscosity = maybe_number_of(t, "viscosity");
    st.energy_interval = t["energy_interval"].value<std::int64_t>();
    st.series_interval = t["series_interval"].value<std::int64_t>();
    st.snapshot_interval = t["snapshot_interval"].value<std::int64_t>();
    for_each_entry(t, "load", [&](const toml::table& l) {
      st.loads.push_back({.plate = text_of(l, "plate"), .velocity = maybe_numbers_of<2>(l, "velocity"),
                          .ramp_time = number_of(l, "ramp_time"), .pressure = maybe_number_of(l, "pressure")});
    });
    c.stages.push_back(std::move(st));
  });

  const toml::table& waves = section_of(r, "waves");
  c.waves.pulse_width = number_of(waves, "pulse_width");
  c.waves.amplitude = number_of(waves, "amplitude");
  c.waves.sponge_width = number_of(waves, "sponge_width");
  c.waves.sponge_damping = number_of(waves, "sponge_damping");
  c.waves.receivers = integer_of(waves, "receivers");
  const toml::table& elastic = section_of(r, "elastic");
  c.elastic.strain = number_of(elastic, "strain");
  c.elastic.gauge_margin = number_of(elastic, "gauge_margin");
  c.elastic.fit_from = number_of(elastic, "fit_from");
  const toml::table& shear = section_of(r, "shear");
  c.shear.drive = text_of(shear, "drive");
  c.shear.load = text_of(shear, "load");
  c.shear.slip_band = number_of(shear, "slip_band");
  c.shear.event_threshold = number_of(shear, "event_threshold");
  c.shear.merge_gap = number_of(shear, "merge_gap");
  c.shear.steady_from = number_of(shear, "steady_from");
  c.shear.profile_bin = number_of(shear, "profile_bin");
  c.shear.steady_tolerance = number_of(shear, "steady_tolerance");
  c.shear.bare_fault = *shear["bare_fault"].value<bool>();

  c.skin = number_of(section_of(r, "neighbour"), "skin");
  c.sort = text_of(section_of(r, "neighbour"), "sort");
  c.sort_order = text_of(section_of(r, "neighbour"), "sort_order");
  {
    const auto g = numbers_of<2>(section_of(r, "neighbour"), "grid");
    const bool unset = g[0] == 0 && g[1] == 0;  // (the default: no grid)
    for (const double v : g)
      if (!unset && !(v >= 1 && v <= 65536 && v == std::floor(v)))
        fail("neighbour.grid: [{}, {}] must be two whole numbers >= 1 (or [0, 0]: no grid)", g[0], g[1]);
    if (!unset && g[0] * g[1] > 65536)
      fail("neighbour.grid: [{}, {}] has more than 65536 tiles", g[0], g[1]);
    if (unset && c.sort_order == "grid")  // (an order chosen for the rank count would not be the serial run's)
      fail("neighbour.grid: sort_order = \"grid\" needs the grid [px, py] (one tile a rank: px py ranks)");
    c.sort_grid = unset ? std::array<int, 2>{1, 1} : std::array<int, 2>{static_cast<int>(g[0]), static_cast<int>(g[1])};
  }
  c.energy_interval = integer_of(section_of(r, "output"), "energy_interval");
  c.series_interval = section_of(r, "output")["series_interval"].value<std::int64_t>().value_or(c.energy_interval);
  c.snapshot_interval = integer_of(section_of(r, "output"), "snapshot_interval");
  c.experiment = text_of(section_of(r, "experiment"), "type");
  const toml::table& fracture = section_of(r, "fracture");
  c.fracture.strain_rate = number_of(fracture, "strain_rate");
  c.fracture.plate_rows = static_cast<int>(integer_of(fracture, "plate_rows"));
  c.fracture.ramp_time = number_of(fracture, "ramp_time");
  c.fracture.confining_pressure = number_of(fracture, "confining_pressure");
  c.progress_seconds = number_of(section_of(r, "output"), "progress");
  c.checkpoint_interval = integer_of(section_of(r, "output"), "checkpoint_interval");
  c.overlap_tolerance = number_of(section_of(r, "check"), "overlap");
  c.runaway_factor = number_of(section_of(r, "check"), "runaway");
  return c;
}

// ---- resolved tree -> TOML text ----------------------------------------------------------------
// Written by hand rather than streamed by toml++, which prints 0.2 as 0.20000000000000001 and sorts
// keys alphabetically; here floats are shortest round-trip and keys follow the schema.

std::string toml_float(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // "1" would read back as an integer
  return s;
}

std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    switch (ch) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f)
          out += fmt::format("\\u{:04X}", static_cast<unsigned char>(ch));
        else
          out += ch;
    }
  }
  return out + "\"";
}

std::string toml_value(const toml::node& node) {
  if (const auto* v = node.as_integer()) return fmt::format("{}", v->get());
  if (const auto* v = node.as_floating_point()) return toml_float(v->get());
  if (const auto* v = node.as_boolean()) return v->get() ? "true" : "false";
  if (const auto* v = node.as_string()) return toml_string(v->get());
  std::vector<std::string> elements;
  for (const toml::node& element : *node.as_array()) elements.push_back(toml_value(element));
  return fmt::format("[{}]", fmt::join(elements, ", "));
}

void write_keys(std::string& out, const toml::table& table, std::string_view section) {
  for (const KeyDef& key : scenario_schema())
    if (key.section() == section)
      if (const toml::node* node = table.get(key.name()))
        out += fmt::format("{} = {}\n", key.name(), toml_value(*node));
}

// The entries of an array of tables at `header` ("stage", "stage.load"), nested arrays after each.
void write_entries(std::string& out, const toml::array& entries, std::string_view section, const std::string& header) {
  for (const toml::node& entry : entries) {
    out += fmt::format("\n[[{}]]\n", header);
    write_keys(out, *entry.as_table(), section);
    for (std::string_view nested : nested_lists(section)) {
      const std::string name(nested.substr(section.size() + 1, nested.size() - section.size() - 3));
      if (const toml::array* sub = (*entry.as_table())[name].as_array())
        write_entries(out, *sub, nested, header + "." + name);
    }
  }
}

std::string to_toml_text(const toml::table& resolved) {
  std::string out;
  for (std::string_view section : schema_sections()) {
    if (section.find("[].") != std::string_view::npos) continue;  // written with their parent entry
    if (section.empty()) {
      write_keys(out, resolved, section);
    } else if (section.ends_with("[]")) {
      const std::string_view list_path = section.substr(0, section.size() - 2);
      if (const toml::array* entries = resolved.at_path(list_path).as_array())
        write_entries(out, *entries, section, std::string(list_path));
    } else if (const toml::table* table = resolved.at_path(section).as_table()) {
      out += fmt::format("\n[{}]\n", section);
      if (section == "time" && resolved.contains("stage")) {
        // With stages time.steps is not used, and giving it is an error: leave it out.
        toml::table time = *table;
        time.erase("steps");
        write_keys(out, time, section);
        continue;
      }
      write_keys(out, *table, section);
    }
  }
  return out;
}

// ---- checks across keys ------------------------------------------------------------------------

void check_rectangle(const std::array<double, 4>& r, std::string_view where) {
  if (!(r[2] > r[0])) fail("{}: xmax must be > xmin, got [{}]", where, fmt::join(r, ", "));
  if (!(r[3] > r[1])) fail("{}: ymax must be > ymin, got [{}]", where, fmt::join(r, ", "));
}

void check_consistency(const Config& c, std::string_view source_name) {
  if (c.name.empty()) fail("name: must not be empty");
  const int sources = int{c.lattice.has_value()} + int{c.packing.has_value()} + int{c.imported.has_value()} +
                      int{!c.particles.empty()};
  if (sources > 1)
    fail("lattice, packing, import, particle: give one of a [lattice], a [packing], an [import] table or "
         "[[particle]] entries, not both");
  if (sources == 0)
    fail("scenario '{}' has no particles: give a [lattice], [packing] or [import] table or [[particle]] entries",
         source_name);

  if (c.particles.empty() && !c.bonds.empty())
    fail("bond.pair: explicit bonds index [[particle]] entries and cannot be used with a [lattice], "
         "[packing] or [import]");
  if (c.packing) {
    const PackingConfig& k = *c.packing;
    check_rectangle(k.region, "packing.region");
    if (k.radius[1] < k.radius[0])
      fail("packing.radius: the largest radius must be >= the smallest, got [{}, {}]", k.radius[0], k.radius[1]);
    if (c.box) fail("boundary.box: the [packing]'s region is the cell; give packing.region only");
    if (k.angle_deg && (c.boundary_x == Boundary::periodic || c.boundary_y == Boundary::periodic))
      fail("packing.angle: a turned packing is cut to its region and needs free boundaries (boundary.x and boundary.y \"free\")");
  }
  if (c.imported && c.imported->format.empty()) {
    const std::string ext = std::filesystem::path(c.imported->file).extension().string();
    if (ext != ".csv" && ext != ".geo")
      fail("import.format: cannot tell the format of '{}' from its extension; give \"csv\" or \"esys\"",
           c.imported->file);
  }
  const auto n = static_cast<std::int64_t>(c.particles.size());
  std::set<std::pair<std::int64_t, std::int64_t>> bonded;
  for (std::size_t b = 0; b < c.bonds.size(); ++b) {
    const BondSpec& bond = c.bonds[b];
    if (bond.i >= n) fail("bond.pair[{}].i: must index the {} particles (0 to {}), got {}", b, n, n - 1, bond.i);
    if (bond.j >= n) fail("bond.pair[{}].j: must index the {} particles (0 to {}), got {}", b, n, n - 1, bond.j);
    if (bond.i == bond.j) fail("bond.pair[{}]: i and j must differ, got {} and {}", b, bond.i, bond.j);
    // A repeated pair would silently double the stiffness.
    if (!bonded.insert(std::minmax(bond.i, bond.j)).second)
      fail("bond.pair[{}]: particles {} and {} are already bonded", b, bond.i, bond.j);
  }

  if (!c.lattice && !c.packing && !c.imported && !c.box) {
    if (c.boundary_x == Boundary::periodic)
      fail("boundary.box: required when boundary.x is \"periodic\" and there is no [lattice]");
    if (c.boundary_y == Boundary::periodic)
      fail("boundary.box: required when boundary.y is \"periodic\" and there is no [lattice]");
  }
  if (c.box) check_rectangle(*c.box, "boundary.box");

  // Plates and walls share one name space: stages and plates.csv refer to them by name.
  std::map<std::string, std::string> driver;
  auto normal_ok = [](const std::array<double, 2>& n) { return std::hypot(n[0], n[1]) > 0; };
  for (std::size_t g = 0; g < c.plates.size(); ++g) {
    const PlateSpec& plate = c.plates[g];
    const std::string where = fmt::format("plate[{}]", g);
    if (plate.name.empty()) fail("{}.name: must not be empty", where);
    if (const auto [it, fresh] = driver.emplace(plate.name, where); !fresh)
      fail("{}.name: '{}' is already used by {}", where, plate.name, it->second);
    check_rectangle(plate.region, where + ".region");
    if (plate.normal && !normal_ok(*plate.normal)) fail("{}.normal: must not be zero", where);
    if (plate.pressure && !plate.normal) fail("{}.normal: needed with a pressure", where);
  }
  if (c.mu_s < c.mu_d) fail("friction.mu_s: must be >= friction.mu_d ({}), got {}", c.mu_d, c.mu_s);
  std::map<std::string, std::size_t> wall_index;
  for (std::size_t w = 0; w < c.walls.size(); ++w) {
    const WallSpec& wall = c.walls[w];
    if (wall.name.empty()) fail("wall[{}].name: must not be empty", w);
    if (const auto [it, fresh] = wall_index.emplace(wall.name, w); !fresh)
      fail("wall[{}].name: '{}' is already used by wall[{}]", w, wall.name, it->second);
    if (std::hypot(wall.normal[0], wall.normal[1]) == 0) fail("wall[{}].normal: must not be zero", w);
    const double ms = wall.mu_s.value_or(c.mu_s), md = wall.mu_d.value_or(c.mu_d);
    if (ms < md) fail("wall[{}].mu_s: must be >= its mu_d ({}), got {}", w, md, ms);
    if (const auto [it, fresh] = driver.emplace(wall.name, fmt::format("wall[{}]", w)); !fresh && it->second.starts_with("plate"))
      fail("wall[{}].name: '{}' is already used by {}", w, wall.name, it->second);
  }
  std::set<std::string> stage_names;
  for (std::size_t s = 0; s < c.stages.size(); ++s) {
    const StageSpec& st = c.stages[s];
    const std::string where = fmt::format("stage[{}]", s);
    if (st.name.empty()) fail("{}.name: must not be empty", where);
    if (!stage_names.insert(st.name).second) fail("{}.name: '{}' is already used by another stage", where, st.name);
    if (st.until == StageEnd::displacement) {
      if (st.plate.empty()) fail("{}.plate: needed with until = \"displacement\"", where);
      if (st.displacement <= 0) fail("{}.displacement: needed with until = \"displacement\"", where);
    } else {  // (given with another end they do nothing: said, not refused, since --set cannot
              // remove a key when it changes a stage's until)
      const char* end = st.until == StageEnd::settled ? "settled" : "steps";
      for (const char* key : {"plate", "displacement"})
        if (key[0] == 'p' ? !st.plate.empty() : st.displacement != 0)
          fmt::print(stderr, "lsm: warning: {}.{} is used only with until = \"displacement\" (this stage's is \"{}\"): "
                     "it does nothing\n", where, key, end);
    }
    if (!st.plate.empty() && !driver.contains(st.plate))
      fail("{}.plate: no plate or wall is named '{}'", where, st.plate);
    for (std::size_t l = 0; l < st.loads.size(); ++l) {
      const LoadChange& load = st.loads[l];
      const std::string lw = fmt::format("{}.load[{}]", where, l);
      const auto it = driver.find(load.plate);
      if (it == driver.end()) fail("{}.plate: no plate or wall is named '{}'", lw, load.plate);
      if (load.pressure && it->second.starts_with("plate")) {
        const auto& p = c.plates[std::stoul(it->second.substr(6))];
        if (!p.normal) fail("{}.pressure: plate '{}' has no normal", lw, load.plate);
      }
    }
  }
  if (c.bond_weibull_shape && !std::isfinite(c.bond_eps_c))
    fail("bond.weibull_shape: needs bond.eps_c (the mean of the drawn critical strains)");
  if ((c.experiment == "stick-slip" || c.experiment == "gouge") && c.shear.load == c.shear.drive)
    fail("shear.load: '{}' is also shear.drive; the load plate holds the other block", c.shear.load);
  if (c.fault) {
    const FaultConfig& f = *c.fault;
    if (!c.lattice && !c.packing && !c.imported)
      fail("fault: splits a [lattice], [packing] or [import]; give one of them");
    if (c.boundary_x != Boundary::periodic)
      fail("fault: the interface is periodic in x; set boundary.x = \"periodic\"");
    if (c.boundary_y != Boundary::free)
      fail("fault: the blocks lie one above the other; set boundary.y = \"free\"");
    if (f.profile == FaultProfileKind::sinusoids && f.modes.empty())
      fail("fault.profile: \"sinusoids\" needs at least one [[fault.mode]]");
    if (f.profile != FaultProfileKind::sinusoids && !f.modes.empty())
      fail("fault.mode: sinusoids are used only with fault.profile = \"sinusoids\"");
    if (f.max_wavelength && *f.max_wavelength < f.min_wavelength)
      fail("fault.max_wavelength: must be >= fault.min_wavelength ({}), got {}", f.min_wavelength,
           *f.max_wavelength);
  }
  if (c.lattice && c.lattice->region) {
    check_rectangle(*c.lattice->region, "lattice.region");
    if (c.boundary_x == Boundary::periodic || c.boundary_y == Boundary::periodic)
      fail("lattice.region: a lattice cut to a rectangle has free sides; set boundary.x and boundary.y = \"free\"");
  }
  if (c.grains) {
    const GrainConfig& g = *c.grains;
    if (g.max_size < g.min_size)
      fail("grains.max_size: must be >= grains.min_size ({}), got {}", g.min_size, g.max_size);
    if (g.region) check_rectangle(*g.region, "grains.region");
    if (g.fill == GrainFill::gouge) {
      if (!c.fault || !(c.fault->gouge_thickness > 0))
        fail("grains.fill: \"gouge\" needs a [fault] with gouge_thickness > 0");
      if (g.region) fail("grains.region: used only with fill = \"block\"");
    }
    if (c.bonds.empty() && !(c.lattice && c.lattice_bonds) && !(c.packing && c.lattice_bonds) && !c.imported)
      fail("grains: grains are grown along bonds; give a [lattice] or [packing] with bond.lattice = true, an [import], or [[bond.pair]] entries");
  }
  if (c.experiment == "fracture" && c.fracture.strain_rate == 0)
    fail("fracture.strain_rate: must not be 0 (> 0 compresses, < 0 pulls)");
  if (c.adaptive && c.dt_min > c.dt) fail("time.dt_min: must be <= time.dt ({}), got {}", c.dt, c.dt_min);
}

// ---- physical units ----------------------------------------------------------------------------

// Scales from a [units] table (zero when absent or incomplete: then no value may carry a unit).
UnitScales unit_scales(const toml::table& doc) {
  UnitScales u;
  const toml::table* t = doc["units"].as_table();
  if (!t) return u;
  const auto E = (*t)["youngs_modulus"].value<double>(), rho = (*t)["density"].value<double>(),
             r0 = (*t)["grain_size"].value<double>();
  if (const auto* out = (*t)["output"].as_string()) u.output_si = out->get() == "SI";
  // The three set the scales together: one or two alone did nothing, unsaid.
  const int given = t->contains("youngs_modulus") + t->contains("density") + t->contains("grain_size");
  if (given > 0 && given < 3)
    fail("units: youngs_modulus, density and grain_size set the scales together; {} missing",
         !t->contains("youngs_modulus") ? "youngs_modulus" : !t->contains("density") ? "density" : "grain_size");
  if (!E || !rho || !r0 || !(*E > 0) || !(*rho > 0) || !(*r0 > 0)) return u;
  const double b = (*t)["thickness"].value<double>().value_or(*r0);
  u.physical = true;
  u.thickness = b;
  u.length = *r0;
  u.stiffness = 8.0 * std::sqrt(3.0) / 15.0 * *E * b;
  u.mass = std::sqrt(3.0) / 2.0 * *rho * *r0 * *r0 * b;
  u.time = std::sqrt(u.mass / u.stiffness);
  return u;
}

// The SI value of one model unit of a key's dimension, and the units it may be written in.
struct Dimension {
  double scale;
  std::vector<std::pair<std::string_view, double>> units;  // name, factor to SI
};

std::optional<Dimension> dimension_of(std::string_view model_unit, const UnitScales& u) {
  const double L = u.length, T = u.time;
  if (model_unit == "r0") return Dimension{L, {{"m", 1}, {"mm", 1e-3}, {"um", 1e-6}, {"km", 1e3}}};
  if (model_unit == "sqrt(m/k)") return Dimension{T, {{"s", 1}, {"ms", 1e-3}, {"us", 1e-6}}};
  if (model_unit == "r0/sqrt(m/k)")
    return Dimension{L / T, {{"m/s", 1}, {"mm/s", 1e-3}, {"um/s", 1e-6}}};
  if (model_unit == "k")
    return Dimension{u.stiffness, {{"N/m", 1}, {"kN/m", 1e3}, {"MN/m", 1e6}, {"GN/m", 1e9}}};
  if (model_unit == "m") return Dimension{u.mass, {{"kg", 1}, {"g", 1e-3}}};
  if (model_unit == "1/sqrt(m/k)") return Dimension{1.0 / T, {{"1/s", 1}}};
  if (model_unit == "k r0/m") return Dimension{L / (T * T), {{"m/s^2", 1}}};
  if (model_unit == "sqrt(k m)") return Dimension{u.mass / T, {{"kg/s", 1}}};
  return std::nullopt;
}

// "0.5 mm/s" -> its value in model units; fails naming the key on a bad number or unit.
double to_model(const KeyDef& key, std::string_view text, const UnitScales& u, const std::string& where) {
  if (key.path.starts_with("units."))
    fail("{}: '{}': the [units] table takes plain numbers, in {}", where, text, key.unit);
  if (!u.physical)
    fail("{}: '{}' has a unit, which needs [units] youngs_modulus, density and grain_size", where, text);
  const auto dim = dimension_of(key.unit, u);
  if (!dim) fail("{}: '{}': this key is dimensionless ({}) and takes no unit", where, text, key.unit);
  const std::string s = trim(text);
  const auto space = s.find_first_of(" \t");
  if (space == std::string::npos) fail("{}: '{}': expected a number and a unit, e.g. \"1 {}\"", where, text, dim->units[0].first);
  double number = 0;
  try {
    std::size_t used = 0;
    number = std::stod(s.substr(0, space), &used);
    if (used != space) throw std::invalid_argument("trailing");
  } catch (const std::exception&) {
    fail("{}: '{}': not a number", where, text);
  }
  const std::string unit = trim(std::string_view(s).substr(space));
  for (const auto& [name, factor] : dim->units)
    if (unit == name) return number * factor / dim->scale;
  std::vector<std::string> names;
  for (const auto& [name, factor] : dim->units) names.emplace_back(name);
  fail("{}: '{}': unit '{}' does not fit this key (use {})", where, text, unit, fmt::join(names, ", "));
}

// "<number> <unit>": a string that is not one is left to the type check ("expected float").
bool looks_like_quantity(std::string_view text) {
  const std::string s = trim(text);
  const auto space = s.find_first_of(" \t");
  if (space == std::string::npos) return false;
  try {
    std::size_t used = 0;
    std::stod(s.substr(0, space), &used);
    return used == space;
  } catch (const std::exception&) {
    return false;
  }
}

// Replaces every float value written with a unit by its value in model units.
void convert_units(toml::table& table, const std::string& schema_prefix, const std::string& where,
                   const UnitScales& u) {
  std::vector<std::string> names;
  for (auto&& [name, node] : table) names.emplace_back(name.str());
  for (const std::string& name : names) {
    toml::node& node = *table.get(name);
    const std::string schema_path = join_path(schema_prefix, name);
    const std::string node_where = join_path(where, name);
    if (const KeyDef* key = find_key(schema_path)) {
      if (key->type == KeyType::floating) {
        if (const auto* text = node.as_string(); text && looks_like_quantity(text->get()))
          table.insert_or_assign(name, to_model(*key, text->get(), u, node_where));
      } else if (key->type == KeyType::float_array) {
        if (auto* values = node.as_array())
          for (std::size_t i = 0; i < values->size(); ++i)
            if (const auto* text = (*values)[i].as_string(); text && looks_like_quantity(text->get())) {
              const double v = to_model(*key, text->get(), u, node_where);
              values->replace(values->cbegin() + static_cast<std::ptrdiff_t>(i), v);
            }
      }
    } else if (auto* sub = node.as_table()) {
      convert_units(*sub, schema_path, node_where, u);
    } else if (auto* entries = node.as_array()) {
      for (std::size_t i = 0; i < entries->size(); ++i)
        if (auto* entry = (*entries)[i].as_table())
          convert_units(*entry, schema_path + "[]", fmt::format("{}[{}]", node_where, i), u);
    }
  }
}

// import.file is relative to the scenario file; it is made absolute once, so that the resolved
// scenario (provenance, checkpoints) names the same file wherever it is read from.
void resolve_import_path(toml::table& doc, std::string_view source_name) {
  toml::table* t = doc["import"].as_table();
  if (!t || !(*t)["file"].is_string()) return;
  namespace fs = std::filesystem;
  const fs::path file((*t)["file"].as_string()->get());
  if (file.is_absolute()) return;
  std::error_code ec;
  const fs::path base = fs::path(std::string(source_name)).parent_path();
  fs::path full = fs::absolute(base / file, ec);
  if (ec) full = base / file;
  t->insert_or_assign("file", full.lexically_normal().string());
}

std::string single_line(std::string_view s) {
  std::string out(s);
  std::ranges::replace(out, '\n', ' ');
  return out;
}

}  // namespace

Config parse_scenario_string(std::string_view toml_text, const std::vector<std::string>& overrides,
                             std::string_view source_name) {
  toml::table doc;
  try {
    doc = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    fail("{}:{}:{}: TOML parse error: {}", source_name, e.source().begin.line, e.source().begin.column,
         single_line(e.description()));
  }
  for (const std::string& override_text : overrides) apply_override(doc, override_text);
  const UnitScales units = unit_scales(doc);
  convert_units(doc, "", "", units);
  validate_document(doc);
  // A self-affine profile's keys on a fault of another profile did nothing, unsaid.
  if (const toml::table* f = doc["fault"].as_table()) {
    const std::string profile = (*f)["profile"].value_or(std::string("flat"));
    if (profile != "self-affine")
      for (const char* key : {"hurst", "rms", "min_wavelength", "max_wavelength"}) {
        const KeyDef* def = find_key(std::string("fault.") + key);
        const auto given = (*f)[key].value<double>();
        // (a resolved scenario, a checkpoint's, holds every default: those are not the user's)
        const bool is_default = given && def && !def->default_text.empty() &&
                                *given == parse_default(*def).get("value")->value<double>().value_or(NAN);
        if (given && !is_default)
          fail("fault.{}: used only with fault.profile = \"self-affine\" (this fault's is \"{}\")", key, profile);
      }
  }
  resolve_import_path(doc, source_name);
  if (doc.contains("stage") && doc.at_path("time.steps"))
    fail("time.steps: not used when [[stage]] entries are given (each stage has its steps: stage[0].steps, ...)");

  std::string default_name = std::filesystem::path(std::string(source_name)).stem().string();
  if (default_name.empty() || default_name == "." || default_name == "..") default_name = "scenario";
  const toml::table resolved = resolve(doc, default_name);

  Config config = to_config(resolved);
  config.units = units;
  if (units.output_si && !units.physical)
    fail("units.output: \"SI\" needs units.youngs_modulus, units.density and units.grain_size");
  check_consistency(config, source_name);
  config.resolved_toml = to_toml_text(resolved);
  return config;
}

Config load_scenario(const std::string& path, const std::vector<std::string>& overrides) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) fail("scenario file '{}' not found", path);
  if (std::filesystem::is_directory(path, ec)) fail("scenario file '{}' is a directory", path);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail("scenario file '{}' cannot be opened", path);
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) fail("scenario file '{}' cannot be read", path);
  return parse_scenario_string(text.str(), overrides, path);
}

}  // namespace lsm
