#pragma once
// Shared by the tests that run the real `lsm` command: files, shell quoting, and a fresh
// temporary folder per test.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <vector>
#include <regex>
#include <cmath>
#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>

namespace lsm::test {

inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

inline void write_text(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
}

// Two files byte for byte; on a difference, its first differing line of each (gtest's own
// EXPECT_EQ on two large strings computes a line diff that can take all the memory).
inline ::testing::AssertionResult same_file(const std::filesystem::path& a, const std::filesystem::path& b) {
  const std::string x = read_text(a), y = read_text(b);
  if (x == y) return ::testing::AssertionSuccess();
  std::size_t at = 0;
  while (at < x.size() && at < y.size() && x[at] == y[at]) ++at;
  const std::size_t start = at == 0 ? 0 : x.rfind('\n', at - 1) + 1;  // (npos + 1 = 0: the first line)
  auto line = [&](const std::string& t) { return t.substr(start, t.find('\n', start) - start); };
  return ::testing::AssertionFailure() << a << " and " << b << " differ at byte " << at << " (" << x.size()
                                       << " and " << y.size() << " bytes): '" << line(x) << "' against '"
                                       << line(y) << "'";
}

// Single-quoted for sh, with embedded quotes escaped.
inline std::string quote(const std::string& s) {
  std::string q = "'";
  for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}

struct Result {
  int code = -1;
  std::string out, err;
};

// Runs `lsm <args>` with `dir` as working directory, stdout and stderr captured.
inline Result run_lsm(const std::filesystem::path& dir, const std::string& args) {
  const std::filesystem::path out = dir / ".stdout", err = dir / ".stderr";
  const std::string cmd = "cd " + quote(dir.string()) + " && " + quote(LSM_EXE) + " " + args +
                          " >" + quote(out.string()) + " 2>" + quote(err.string()) + " </dev/null";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_text(out);
  r.err = read_text(err);
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

// A number of summary.json by its key (a failure when it is missing).
inline double json_number(const std::string& json, const std::string& key) {
  std::smatch m;
  const std::regex re("\"" + key + "\"\\s*:\\s*([-+0-9.eE]+)");
  if (!std::regex_search(json, m, re)) {
    ADD_FAILURE() << "summary.json has no number " << key;
    return NAN;
  }
  return std::stod(m[1].str());
}

// series.csv (or any numeric CSV) as columns by name.
inline std::vector<std::vector<double>> read_columns(const std::filesystem::path& path, const std::vector<std::string>& names) {
  std::istringstream in(read_text(path));
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream h(line);
  for (std::string cell; std::getline(h, cell, ',');) header.push_back(cell);
  std::vector<int> at;
  for (const std::string& n : names) {
    const auto it = std::find(header.begin(), header.end(), n);
    EXPECT_NE(it, header.end()) << "no column " << n << " in " << line;
    at.push_back(static_cast<int>(it - header.begin()));
  }
  std::vector<std::vector<double>> cols(names.size());
  while (std::getline(in, line)) {
    std::vector<double> cells;
    std::stringstream s(line);
    for (std::string cell; std::getline(s, cell, ',');) cells.push_back(std::stod(cell));
    for (std::size_t k = 0; k < names.size(); ++k) cols[k].push_back(cells[static_cast<std::size_t>(at[k])]);
  }
  return cols;
}

// A fresh folder per test, named after the suite and the test; removed afterwards.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           ("lsm-" + std::string(info->test_suite_name()) + "-" + info->name() + "-" +
            std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
};

}  // namespace lsm::test
