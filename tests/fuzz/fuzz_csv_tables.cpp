// The CSV readers of pipeline and segmentation on arbitrary text: the generic table (with its
// number and integer cells), the organ table and the label table.
#include <algorithm>

#include "fuzz_support.hpp"
#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/organ_table.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace prostasim;
  try {
    const pipeline::CsvTable table = pipeline::CsvTable::from_text(fuzz::as_text(data, size), "fuzz.csv");
    // The first rows and columns: cells are looked up by column name, so a table of thousands
    // of columns would make this loop (not the reader) quadratic.
    const std::size_t columns = std::min<std::size_t>(table.columns().size(), 16);
    for (std::size_t row = 0; row < std::min<std::size_t>(table.row_count(), 64); ++row) {
      for (std::size_t c = 0; c < columns; ++c) {
        const std::string& column = table.columns()[c];
        try {
          (void)table.number(row, column);
        } catch (const pipeline::InputError&) {
        }
        try {
          (void)table.integer(row, column);
        } catch (const pipeline::InputError&) {
        }
      }
    }
    (void)table.to_text();
  } catch (const pipeline::InputError&) {
  }
  const auto path = fuzz::write_input("table.csv", data, size);
  try {
    (void)segmentation::OrganTable::read_csv(path);
  } catch (const pipeline::InputError&) {
  }
  try {
    (void)segmentation::LabelMapping::read_csv(path);
  } catch (const pipeline::InputError&) {
  }
  return 0;
}
