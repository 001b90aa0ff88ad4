// Organ table and label tables: the bundled data files, and refusal of malformed tables.
#include <gtest/gtest.h>

#include <fstream>

#include "peer_support.hpp"
#include "prostasim/pipeline/errors.hpp"
#include "prostasim/segmentation/organ_table.hpp"
#include "test_paths.hpp"

namespace prostasim::segmentation {
namespace {
namespace fs = std::filesystem;

const fs::path data_dir = prostasim::testing::source_dir() / "data";

TEST(OrganTable, CanonicalTableHasTheSixOrgansOfTheStudy) {
  const segmentation::OrganTable table = segmentation::OrganTable::read_csv(data_dir / "organs.csv");
  ASSERT_EQ(table.organs().size(), 6u);
  const std::vector<std::pair<std::string, segmentation::OrganKind>> expected = {
      {"adipose", segmentation::OrganKind::soft},     {"prostate", segmentation::OrganKind::soft},
      {"bladder", segmentation::OrganKind::soft},     {"rectal_wall", segmentation::OrganKind::soft},
      {"pubic_bone", segmentation::OrganKind::rigid}, {"spine", segmentation::OrganKind::rigid}};
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const segmentation::Organ* organ = table.find_by_id(static_cast<int>(i) + 1);
    ASSERT_NE(organ, nullptr);
    EXPECT_EQ(organ->name, expected[i].first);
    EXPECT_EQ(organ->kind, expected[i].second);
    EXPECT_EQ(table.find_by_name(expected[i].first), organ);
  }
  EXPECT_EQ(table.find_by_id(0), nullptr);
  EXPECT_EQ(table.find_by_name("liver"), nullptr);
}

TEST(OrganTable, WriteThenReadGivesTheSameTable) {
  testing::ScratchDir scratch("organ_table");
  const segmentation::OrganTable table = segmentation::OrganTable::read_csv(data_dir / "organs.csv");
  table.write_csv(scratch.path() / "organs.csv");
  const segmentation::OrganTable back = segmentation::OrganTable::read_csv(scratch.path() / "organs.csv");
  ASSERT_EQ(back.organs().size(), table.organs().size());
  for (std::size_t i = 0; i < table.organs().size(); ++i) {
    EXPECT_EQ(back.organs()[i].id, table.organs()[i].id);
    EXPECT_EQ(back.organs()[i].name, table.organs()[i].name);
    EXPECT_EQ(back.organs()[i].kind, table.organs()[i].kind);
  }
}

TEST(LabelMapping, BundledLabelTablesMapToCanonicalOrgans) {
  const segmentation::OrganTable organs = segmentation::OrganTable::read_csv(data_dir / "organs.csv");
  for (const char* name : {"phantom.csv", "msd_task05_prostate.csv"}) {
    const segmentation::LabelMapping mapping = segmentation::LabelMapping::read_csv(data_dir / "label_tables" / name);
    EXPECT_FALSE(mapping.organ_of_label.empty()) << name;
    for (const auto& [label, organ] : mapping.organ_of_label)
      EXPECT_NE(organs.find_by_name(organ), nullptr) << name << ": " << organ;
  }
  const segmentation::LabelMapping msd =
      segmentation::LabelMapping::read_csv(data_dir / "label_tables" / "msd_task05_prostate.csv");
  EXPECT_EQ(msd.organ_of_label.at(1), "prostate");
  EXPECT_EQ(msd.organ_of_label.at(2), "prostate");  // two zones, one organ
}

std::string input_error_of(const std::string& header, const std::string& body, bool organ_table) {
  testing::ScratchDir scratch("bad_table");
  const fs::path file = scratch.path() / "table.csv";
  std::ofstream(file) << header << "\n" << body;
  try {
    if (organ_table) {
      segmentation::OrganTable::read_csv(file);
    } else {
      segmentation::LabelMapping::read_csv(file);
    }
  } catch (const pipeline::InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(file.string()), std::string::npos) << message;
    return message;
  }
  return "NO ERROR";
}

TEST(OrganTable, MalformedTablesAreRefusedNamingFileAndLine) {
  EXPECT_NE(input_error_of("id,organ", "1,adipose\n", true).find("header"), std::string::npos);
  EXPECT_NE(input_error_of("id,organ,kind", "1,adipose,squishy\n", true).find(":2:"),
            std::string::npos);
  EXPECT_NE(input_error_of("id,organ,kind", "1,adipose,soft\n1,prostate,soft\n", true)
                .find("twice"),
            std::string::npos);
  EXPECT_NE(input_error_of("id,organ,kind", "x,adipose,soft\n", true).find("not an integer"),
            std::string::npos);
  EXPECT_NE(input_error_of("id,organ,kind", "0,adipose,soft\n", true).find("positive"),
            std::string::npos);
  EXPECT_NE(input_error_of("id,organ,kind", "1,Adipose Tissue,soft\n", true).find("snake_case"),
            std::string::npos);
  EXPECT_NE(input_error_of("id,organ,kind", "", true).find("no organ"), std::string::npos);
  EXPECT_NE(input_error_of("label,organ", "1,prostate\n1,bladder\n", false).find("twice"),
            std::string::npos);
  EXPECT_NE(input_error_of("label,organ", "0,prostate\n", false).find("background"),
            std::string::npos);
  EXPECT_NE(input_error_of("label,organ", "1,prostate,extra\n", false).find("fields"),
            std::string::npos);
  EXPECT_EQ(input_error_of("# comment\nlabel,organ", "\n7, prostate \n", false), "NO ERROR");
}

TEST(OrganTable, MissingFileIsAnInputError) {
  EXPECT_THROW(segmentation::OrganTable::read_csv("/nonexistent/organs.csv"), pipeline::InputError);
  EXPECT_THROW(segmentation::LabelMapping::read_csv("/nonexistent/labels.csv"), pipeline::InputError);
}

}  // namespace
}  // namespace prostasim::segmentation
