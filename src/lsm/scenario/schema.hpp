#pragma once
// The scenario schema: every TOML key a scenario may contain, declared once, with its type, unit,
// default, allowed range and meaning. scenario.cpp validates against it; `lsm keys` prints it.
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace lsm {

enum class KeyType {
  integer,      // TOML integer
  floating,     // TOML float; an integer is accepted and converted
  string,       // TOML string
  boolean,      // TOML boolean
  float_array,  // TOML array of exactly KeyDef::length numbers
  choice,       // TOML string, one of KeyDef::choices
};

// What happens when a key is absent from the scenario.
enum class Presence {
  defaulted,  // KeyDef::default_text is a TOML literal that is used instead
  required,   // absence is an error
  optional,   // absent is meaningful; KeyDef::default_text says what it means (for the docs)
};

struct Limit {  // one end of an allowed range
  double value;
  bool inclusive;
};

struct KeyDef {
  // Dotted path. "[]" marks an array of tables: "particle[].x" is key x of every [[particle]];
  // top-level keys have no dot ("name").
  std::string path;
  KeyType type = KeyType::floating;
  std::size_t length = 0;            // float_array only
  std::vector<std::string> choices;  // choice only
  std::string unit;                  // model units ("r0", "sqrt(m/k)", ...) or "-" for dimensionless
  Presence presence = Presence::defaulted;
  std::string default_text;          // see Presence
  std::optional<Limit> min, max;     // applies to numbers and to every element of a float_array
  std::string doc;                   // one line

  std::string_view section() const;  // path before the last '.', "" for top-level keys
  std::string_view name() const;     // path after the last '.'
};

// All keys, grouped by section, in the order they are documented.
const std::vector<KeyDef>& scenario_schema();

// The key with exactly this path ("time.dt", "particle[].x"), or nullptr.
const KeyDef* find_key(std::string_view path);

// "integer", "float", "float[2]", "string", "bool", "enum".
std::string describe_type(const KeyDef& key);
// "> 0", ">= 1 and <= 100", "\"free\" or \"periodic\"", or "any".
std::string describe_allowed(const KeyDef& key);
// "0.2", "required", or the meaning of absence.
std::string describe_default(const KeyDef& key);

// The schema as a Markdown reference (docs/scenario.md is this text, byte for byte).
std::string schema_markdown();

}  // namespace lsm
