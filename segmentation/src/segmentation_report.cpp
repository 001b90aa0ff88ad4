#include "prostasim/segmentation/segmentation_report.hpp"

#include <cstdint>
#include <set>

#include <fmt/format.h>

namespace prostasim::segmentation {

nlohmann::json clean_label_report(const LabelImage& clean, const OrganTable& organs,
                                  const CleaningReport& cleaning, const LabelImage* truth) {
  nlohmann::json organ_summary = summarize_organs(clean, organs, truth);
  nlohmann::json cleaning_json = to_json(cleaning);
  for (auto& [name, entry] : organ_summary.items())
    if (cleaning_json["organs"].contains(name)) entry.update(cleaning_json["organs"][name]);
  cleaning_json.erase("organs");
  const auto& frame = clean.geometry.voxel_to_world;
  return {{"organs", organ_summary},
          {"absent_organs", cleaning.absent_organs},
          {"cleaning", cleaning_json},
          {"voxel_to_world", {frame.row(0), frame.row(1), frame.row(2)}},
          {"dims", clean.geometry.dims}};
}

OrganTable organs_present(const LabelImage& image, const OrganTable& organs) {
  OrganTable present;
  const std::set<std::int32_t> ids(image.voxels.begin(), image.voxels.end());
  for (const Organ& organ : organs.organs())
    if (ids.count(organ.id)) present.add(organ);
  return present;
}

std::string organ_summary_text(const nlohmann::json& clean_report) {
  std::string text;
  for (const auto& [name, entry] : clean_report.at("organs").items())
    text += fmt::format("  {:<12} {:>9} voxels {:>10.0f} mm3  components {}/{} dropped{}\n", name,
                        entry.at("voxel_count").get<std::int64_t>(), entry.at("volume_mm3").get<double>(),
                        entry.value("components_dropped", 0), entry.value("components_found", 1),
                        entry.contains("dice") ? fmt::format("  Dice {:.4f}", entry["dice"].get<double>()) : "");
  std::string absent;
  for (const auto& name : clean_report.at("absent_organs")) absent += (absent.empty() ? "" : ", ") + name.get<std::string>();
  if (!absent.empty()) text += "  absent organs: " + absent + "\n";
  return text;
}

}  // namespace prostasim::segmentation
