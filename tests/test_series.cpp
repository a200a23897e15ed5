// The series writer: fixed header, full-precision rows, refusal of a row of the wrong width.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "lsm/experiment/series.hpp"
#include "process_support.hpp"

namespace lsm {
namespace {

using test::read_text;
class SeriesCsvTest : public test::TempDirTest {};

TEST_F(SeriesCsvTest, WritesHeaderAndRoundTripsDoubles) {
  const auto path = dir() / "series.csv";
  {
    SeriesCsv csv(path, {"step", "time", "stress"});
    csv.row({10, 0.1, 1.0 / 3.0});
    EXPECT_THROW(csv.row({1, 2}), std::logic_error);
  }
  std::istringstream in(read_text(path));
  std::string header, row;
  std::getline(in, header);
  std::getline(in, row);
  EXPECT_EQ(header, "step,time,stress");
  EXPECT_EQ(row.substr(0, 7), "10,0.1,");
  EXPECT_EQ(std::stod(row.substr(7)), 1.0 / 3.0);  // 17 digits read back exactly
}

TEST_F(SeriesCsvTest, AppendsWithoutASecondHeader) {
  const auto path = dir() / "plates.csv";
  { SeriesCsv csv(path, {"step", "time", "plate", "x"}); csv.row("top", {1, 0.5, 2.0}); }
  { SeriesCsv csv(path, {"step", "time", "plate", "x"}, true); csv.row("top", {2, 1.0, 3.0}); }
  EXPECT_EQ(read_text(path), "step,time,plate,x\n1,0.5,top,2\n2,1,top,3\n");
}

}  // namespace
}  // namespace lsm
