#include <gtest/gtest.h>

#include <cmath>

#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"

using namespace prostasim;

TEST(CsvTable, ReadsNumbersByColumnNameSkippingComments) {
  const auto table = pipeline::CsvTable::from_text("# markers\nmarker,x_mm\n1, 2.5\n\n2,-1e-3\n", "m.csv");
  ASSERT_EQ(table.row_count(), 2u);
  EXPECT_EQ(table.integer(0, "marker"), 1);
  EXPECT_DOUBLE_EQ(table.number(1, "x_mm"), -1e-3);
}

TEST(CsvTable, ErrorsNameFileLineAndColumn) {
  try {
    pipeline::CsvTable::from_text("a,b\n1,2\n3\n", "ragged.csv");
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ragged.csv:3"), std::string::npos) << e.what();
  }
  const auto table = pipeline::CsvTable::from_text("marker,x_mm\n1,nan\n", "nan.csv");
  EXPECT_THROW(table.number(0, "x_mm"), pipeline::InputError);
  try {
    table.require_columns({"marker", "y_mm", "z_mm"});
    FAIL();
  } catch (const pipeline::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("y_mm, z_mm"), std::string::npos) << e.what();
  }
}

TEST(CsvTable, FormatNumberRoundTripsShortly) {
  EXPECT_EQ(pipeline::format_number(0.5), "0.5");
  const double third = 1.0 / 3.0;
  EXPECT_EQ(std::strtod(pipeline::format_number(third).c_str(), nullptr), third);
}
