#include "lsm/model/import.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fmt/format.h>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string_view>

#include "lsm/core/error.hpp"

namespace lsm {
namespace {

// Lines of a text file with their numbers, for messages "FILE:LINE: ...".
class LineReader {
 public:
  explicit LineReader(const std::string& path) : path_(path), in_(path, std::ios::binary) {
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec))
      throw InputError(fmt::format("import.file: '{}' is a folder, not a file", path));
    if (!in_) throw InputError(fmt::format("import.file: '{}' cannot be opened", path));
  }
  // The next line that is not blank (nor a # comment when `comments`); false at the end.
  bool next(std::string& line, bool comments) {
    while (std::getline(in_, line)) {
      ++number_;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (number_ == 1 && line.starts_with("\xEF\xBB\xBF")) line.erase(0, 3);  // a UTF-8 byte-order mark
      const auto first = line.find_first_not_of(" \t");
      if (first == std::string::npos || (comments && line[first] == '#')) continue;
      return true;
    }
    return false;
  }
  template <typename... Args>
  [[noreturn]] void fail(fmt::format_string<Args...> format, Args&&... args) const {
    throw InputError(fmt::format("{}:{}: {}", path_, number_, fmt::format(format, std::forward<Args>(args)...)));
  }
  [[noreturn]] void fail_at_end(std::string_view what) const {
    throw InputError(fmt::format("{}:{}: the file ends before {}", path_, number_, what));
  }

 private:
  std::string path_;
  std::ifstream in_;
  std::int64_t number_ = 0;
};

std::vector<std::string_view> split(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  std::size_t at = 0;
  while (true) {
    if (sep == ' ') {
      at = line.find_first_not_of(" \t", at);
      if (at == std::string_view::npos) break;
      const auto end = line.find_first_of(" \t", at);
      out.push_back(line.substr(at, end == std::string_view::npos ? std::string_view::npos : end - at));
      if (end == std::string_view::npos) break;
      at = end;
    } else {
      const auto end = line.find(sep, at);
      std::string_view field = line.substr(at, end == std::string_view::npos ? std::string_view::npos : end - at);
      const auto a = field.find_first_not_of(" \t"), b = field.find_last_not_of(" \t");
      out.push_back(a == std::string_view::npos ? std::string_view{} : field.substr(a, b - a + 1));
      if (end == std::string_view::npos) break;
      at = end + 1;
    }
  }
  return out;
}

std::optional<double> parse_number(std::string_view s) {
  double v = 0;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<std::int64_t> parse_integer(std::string_view s) {
  std::int64_t v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

double number_field(const LineReader& r, std::string_view s, std::string_view what) {
  const auto v = parse_number(s);
  if (!v) r.fail("{}: '{}' is not a number", what, s);
  return *v;
}

std::int64_t integer_field(const LineReader& r, std::string_view s, std::string_view what) {
  const auto v = parse_integer(s);
  if (!v) r.fail("{}: '{}' is not an integer", what, s);
  return *v;
}

// Adds a bond between rows a and b, refusing a particle bonded to itself or a pair bonded twice.
void add_bond(const LineReader& r, ImportedPacking& p, std::set<std::pair<std::size_t, std::size_t>>& seen,
              std::size_t a, std::size_t b) {
  if (a == b) r.fail("a particle cannot be bonded to itself");
  const auto pair = std::minmax(a, b);
  if (!seen.insert(pair).second) r.fail("this pair is already bonded");
  p.bonds.push_back(pair);
}

void check_radius(const LineReader& r, double radius) {
  if (!(radius > 0)) r.fail("radius must be > 0, got {}", radius);
}

}  // namespace

ImportedPacking read_esys_geometry(const std::string& path) {
  LineReader r(path);
  ImportedPacking p;
  std::string line;
  if (!r.next(line, false)) r.fail_at_end("its first line 'LSMGeometry 1.2'");
  {
    const auto f = split(line, ' ');
    if (f.size() != 2 || f[0] != "LSMGeometry")
      r.fail("expected 'LSMGeometry 1.2' (an ESyS-Particle geometry file), got '{}'", line);
    if (f[1] != "1.2") r.fail("LSMGeometry version {} is not read (1.2 is)", f[1]);
  }
  bool two_d = false, has_dimension = false;
  // Header lines up to BeginParticles.
  while (true) {
    if (!r.next(line, false)) r.fail_at_end("BeginParticles");
    const auto f = split(line, ' ');
    if (f[0] == "BeginParticles") break;
    if (f[0] == "BoundingBox") {
      if (f.size() != 7) r.fail("BoundingBox: expected 6 numbers (min x y z, max x y z), got {}", f.size() - 1);
      std::array<double, 6> b{};
      for (int k = 0; k < 6; ++k) b[k] = number_field(r, f[k + 1], "BoundingBox");
      if (!(b[3] > b[0] && b[4] > b[1]))
        r.fail("BoundingBox: the max corner ({}, {}) must lie above and right of the min corner ({}, {})", b[3], b[4],
               b[0], b[1]);
      p.bounding_box = std::array<double, 4>{b[0], b[1], b[3], b[4]};
    } else if (f[0] == "PeriodicBoundaries") {
      if (f.size() != 4) r.fail("PeriodicBoundaries: expected 3 flags (x y z), got {}", f.size() - 1);
      for (int k = 0; k < 2; ++k) {
        const std::int64_t v = integer_field(r, f[k + 1], "PeriodicBoundaries");
        if (v != 0 && v != 1) r.fail("PeriodicBoundaries: flags are 0 or 1, got {}", v);
        p.periodic[k] = v == 1;
      }
    } else if (f[0] == "Dimension") {
      if (f.size() != 2 || (f[1] != "2D" && f[1] != "3D")) r.fail("Dimension: expected 2D or 3D, got '{}'", line);
      if (f[1] == "3D") r.fail("Dimension 3D: only 2D geometries can be read");
      two_d = has_dimension = true;
    } else {
      r.fail("unknown header line '{}' (expected BoundingBox, PeriodicBoundaries, Dimension or BeginParticles)", line);
    }
  }
  if (!has_dimension || !two_d) r.fail("BeginParticles before the header line 'Dimension 2D'");
  if (!r.next(line, false)) r.fail_at_end("the particle type line");
  const std::string type(split(line, ' ')[0]);
  const std::size_t min_fields = 6;
  if (!r.next(line, false)) r.fail_at_end("the particle count");
  const std::int64_t count = integer_field(r, split(line, ' ')[0], "particle count");
  if (count < 1 || split(line, ' ').size() != 1) r.fail("expected the number of particles, got '{}'", line);
  std::map<std::int64_t, std::size_t> row_of;
  for (std::int64_t k = 0; k < count; ++k) {
    if (!r.next(line, false)) r.fail_at_end(fmt::format("particle {} of {}", k + 1, count));
    const auto f = split(line, ' ');
    if (f[0] == "EndParticles") r.fail("EndParticles after {} particles; the block's count is {}", k, count);
    if (f.size() < min_fields || (type == "Simple" && f.size() != min_fields))
      r.fail("expected 'x y z radius id tag' ({} particle), got {} fields", type, f.size());
    const double x = number_field(r, f[0], "x"), y = number_field(r, f[1], "y");
    number_field(r, f[2], "z");
    const double radius = number_field(r, f[3], "radius");
    check_radius(r, radius);
    const std::int64_t id = integer_field(r, f[4], "id"), tag = integer_field(r, f[5], "tag");
    if (tag < 0 || tag > 0xffffffffLL) r.fail("tag must be between 0 and 4294967295, got {}", tag);
    if (!row_of.emplace(id, p.x.size()).second) r.fail("particle id {} appears twice", id);
    p.x.push_back(x);
    p.y.push_back(y);
    p.radius.push_back(radius);
    p.tags.push_back(static_cast<std::uint32_t>(tag));
  }
  if (!r.next(line, false) || split(line, ' ')[0] != "EndParticles")
    r.fail("expected EndParticles after {} particles", count);
  // The bonds, if any.
  if (!r.next(line, false)) return p;
  if (split(line, ' ')[0] != "BeginConnect") r.fail("expected BeginConnect, got '{}'", line);
  if (!r.next(line, false)) r.fail_at_end("the bond count");
  const auto cf = split(line, ' ');
  const std::int64_t bonds = integer_field(r, cf[0], "bond count");
  if (bonds < 0 || cf.size() != 1) r.fail("expected the number of bonds, got '{}'", line);
  std::set<std::pair<std::size_t, std::size_t>> seen;
  for (std::int64_t k = 0; k < bonds; ++k) {
    if (!r.next(line, false)) r.fail_at_end(fmt::format("bond {} of {}", k + 1, bonds));
    const auto f = split(line, ' ');
    if (f[0] == "EndConnect") r.fail("EndConnect after {} bonds; the block's count is {}", k, bonds);
    if (f.size() != 3) r.fail("expected 'id1 id2 tag', got {} fields", f.size());
    std::size_t rows[2];
    for (int e = 0; e < 2; ++e) {
      const std::int64_t id = integer_field(r, f[e], e == 0 ? "id1" : "id2");
      const auto it = row_of.find(id);
      if (it == row_of.end()) r.fail("bond to particle id {}, which the particle block does not have", id);
      rows[e] = it->second;
    }
    integer_field(r, f[2], "bond tag");
    add_bond(r, p, seen, rows[0], rows[1]);
  }
  if (!r.next(line, false) || split(line, ' ')[0] != "EndConnect") r.fail("expected EndConnect after {} bonds", bonds);
  if (r.next(line, false)) r.fail("unexpected line after EndConnect: '{}'", line);
  return p;
}

ImportedPacking read_particle_csv(const std::string& path) {
  LineReader r(path);
  ImportedPacking p;
  std::string line;
  if (!r.next(line, true)) r.fail_at_end("its header line (x,y,radius,...)");
  const auto names = split(line, ',');
  std::map<std::string, std::size_t, std::less<>> column;
  for (std::size_t k = 0; k < names.size(); ++k) {
    static const std::set<std::string_view> known = {"x", "y", "radius", "mass", "vx", "vy", "tags", "id"};
    if (!known.contains(names[k]))
      r.fail("unknown column '{}' (columns: x, y, radius, and optionally mass, vx, vy, tags, id)", names[k]);
    if (!column.emplace(std::string(names[k]), k).second) r.fail("column '{}' appears twice", names[k]);
  }
  for (const char* need : {"x", "y", "radius"})
    if (!column.contains(need)) r.fail("the header has no '{}' column", need);
  auto at = [&](std::string_view name) { const auto it = column.find(name); return it == column.end() ? -1L : static_cast<long>(it->second); };
  const long cm = at("mass"), cvx = at("vx"), cvy = at("vy"), ct = at("tags"), cid = at("id");
  std::map<std::int64_t, std::size_t> row_of;
  bool bonds_follow = false;
  while (r.next(line, true)) {
    const auto f = split(line, ',');
    if (f.size() == 1 && f[0] == "bonds") { bonds_follow = true; break; }
    if (f.size() != names.size()) r.fail("expected {} fields (as the header), got {}", names.size(), f.size());
    const double radius = number_field(r, f[column["radius"]], "radius");
    check_radius(r, radius);
    p.x.push_back(number_field(r, f[column["x"]], "x"));
    p.y.push_back(number_field(r, f[column["y"]], "y"));
    p.radius.push_back(radius);
    if (cm >= 0) {
      const double m = number_field(r, f[cm], "mass");
      if (!(m > 0)) r.fail("mass must be > 0, got {}", m);
      p.mass.push_back(m);
    }
    if (cvx >= 0) p.vx.push_back(number_field(r, f[cvx], "vx"));
    if (cvy >= 0) p.vy.push_back(number_field(r, f[cvy], "vy"));
    if (ct >= 0) {
      const std::int64_t t = integer_field(r, f[ct], "tags");
      if (t < 0 || t > 0xffffffffLL) r.fail("tags must be between 0 and 4294967295, got {}", t);
      p.tags.push_back(static_cast<std::uint32_t>(t));
    }
    const std::int64_t id = cid >= 0 ? integer_field(r, f[cid], "id") : static_cast<std::int64_t>(p.x.size() - 1);
    if (!row_of.emplace(id, p.x.size() - 1).second) r.fail("particle id {} appears twice", id);
  }
  if (p.x.empty()) r.fail("no particles before {}", bonds_follow ? "'bonds'" : "the end of the file");
  if (cvx >= 0 && cvy < 0) p.vy.assign(p.x.size(), 0.0);
  if (cvy >= 0 && cvx < 0) p.vx.assign(p.x.size(), 0.0);
  if (!bonds_follow) return p;
  if (!r.next(line, true)) r.fail_at_end("the bond header 'i,j'");
  const auto bond_names = split(line, ',');
  if (bond_names.size() != 2 || bond_names[0] != "i" || bond_names[1] != "j")
    r.fail("expected the bond header 'i,j', got '{}'", line);
  std::set<std::pair<std::size_t, std::size_t>> seen;
  while (r.next(line, true)) {
    const auto f = split(line, ',');
    if (f.size() != 2) r.fail("expected 2 fields 'i,j', got {}", f.size());
    std::size_t rows[2];
    for (int e = 0; e < 2; ++e) {
      const std::int64_t id = integer_field(r, f[e], e == 0 ? "i" : "j");
      const auto it = row_of.find(id);
      if (it == row_of.end())
        r.fail("bond to particle {}, which is not in the file ({})", id, cid >= 0 ? "by id" : "rows from 0");
      rows[e] = it->second;
    }
    add_bond(r, p, seen, rows[0], rows[1]);
  }
  return p;
}

ImportedPacking read_packing_file(const std::string& path, const std::string& format) {
  if (format == "esys") return read_esys_geometry(path);
  if (format == "csv") return read_particle_csv(path);
  throw InputError(fmt::format("import.format: '{}' is not a known format (csv, esys)", format));
}

}  // namespace lsm
