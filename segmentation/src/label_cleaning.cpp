#include "prostasim/segmentation/label_cleaning.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::segmentation {
namespace {

int id_or(const OrganTable& organs, const std::string& name, int fallback) {
  const Organ* organ = organs.find_by_name(name);
  return organ ? organ->id : fallback;
}

std::vector<bool> mask_of(const LabelImage& image, std::int32_t label) {
  std::vector<bool> mask(image.voxels.size());
  for (std::size_t v = 0; v < mask.size(); ++v) mask[v] = image.voxels[v] == label;
  return mask;
}

// Voxels of label 0 enclosed, within their k-slice, by `wall` (4-connected flood from the slice
// border through non-wall voxels does not reach them): the lumen of a tube along k.
std::vector<bool> in_plane_lumen(const LabelImage& image, std::int32_t wall) {
  const ImageGeometry& g = image.geometry;
  std::vector<bool> lumen(image.voxels.size(), false);
  std::vector<bool> reached(static_cast<std::size_t>(g.dims[0] * g.dims[1]));
  std::vector<std::int64_t> stack;
  for (std::int64_t k = 0; k < g.dims[2]; ++k) {
    std::fill(reached.begin(), reached.end(), false);
    auto push = [&](std::int64_t i, std::int64_t j) {
      const std::int64_t s = i + g.dims[0] * j;
      if (reached[s] || image.at(i, j, k) == wall) return;
      reached[s] = true;
      stack.push_back(s);
    };
    for (std::int64_t i = 0; i < g.dims[0]; ++i) {
      push(i, 0);
      push(i, g.dims[1] - 1);
    }
    for (std::int64_t j = 0; j < g.dims[1]; ++j) {
      push(0, j);
      push(g.dims[0] - 1, j);
    }
    while (!stack.empty()) {
      const std::int64_t s = stack.back();
      stack.pop_back();
      const std::int64_t i = s % g.dims[0], j = s / g.dims[0];
      if (i > 0) push(i - 1, j);
      if (i + 1 < g.dims[0]) push(i + 1, j);
      if (j > 0) push(i, j - 1);
      if (j + 1 < g.dims[1]) push(i, j + 1);
    }
    for (std::int64_t j = 0; j < g.dims[1]; ++j)
      for (std::int64_t i = 0; i < g.dims[0]; ++i)
        if (!reached[i + g.dims[0] * j] && image.at(i, j, k) == 0) lumen[g.index(i, j, k)] = true;
  }
  return lumen;
}

// Keeps the face-connected piece of the labelled foreground with the most voxels (the body);
// the others become 0. Per-organ cleaning keeps every surrounding-tissue pocket, so pieces of it
// outside the body (rib fragments merged into adipose behind a thorax) would otherwise reach the
// mesh as parts touching nothing, and a simulation as unconstrained rigid motion.
DetachedPieces keep_body(LabelImage& image, const OrganTable& organs) {
  std::vector<bool> labelled(image.voxels.size());
  for (std::size_t v = 0; v < labelled.size(); ++v) labelled[v] = image.voxels[v] != 0;
  const Components pieces = connected_components(image.geometry, labelled);
  DetachedPieces detached;
  if (pieces.sizes.size() <= 1) return detached;
  const std::int64_t body = pieces.largest();
  std::set<std::int32_t> labels;
  for (std::size_t v = 0; v < image.voxels.size(); ++v) {
    const std::int32_t c = pieces.component_of_voxel[v];
    if (c < 0 || c == body) continue;
    labels.insert(image.voxels[v]);
    image.voxels[v] = 0;
    ++detached.voxels;
  }
  detached.count = static_cast<std::int64_t>(pieces.sizes.size()) - 1;
  detached.volume_mm3 = detached.voxels * image.geometry.voxel_volume_mm3();
  for (const Organ& organ : organs.organs())
    if (labels.count(organ.id)) detached.organs.push_back(organ.name);
  return detached;
}

}  // namespace

LabelImage map_to_canonical(const LabelImage& raw, const LabelMapping& mapping,
                            const OrganTable& organs, bool ignore_unmapped,
                            const std::string& label_map_name, const std::string& table_name,
                            MappingReport& report) {
  std::map<int, int> canonical_of;
  for (const auto& [label, organ_name] : mapping.organ_of_label) {
    const Organ* organ = organs.find_by_name(organ_name);
    PROSTASIM_CHECK(organ != nullptr, pipeline::InputError,
                    fmt::format("{}: label {} names organ \"{}\", which the organ table does not "
                                "know",
                                table_name, label, organ_name));
    canonical_of[label] = organ->id;
  }
  std::map<int, std::int64_t> histogram;
  for (std::int32_t v : raw.voxels)
    if (v != 0) ++histogram[v];
  std::int64_t labelled = 0;
  for (const auto& [label, n] : histogram) {
    report.labels_present.push_back(label);
    labelled += n;
    if (canonical_of.count(label)) {
      report.mapped_voxels += n;
    } else {
      report.unmapped_label_voxels[label] = n;
    }
  }
  PROSTASIM_CHECK(report.mapped_voxels > 0, pipeline::InputError,
                  fmt::format("{}: none of the labels of {} occurs in this label map (it holds {} "
                              "non-zero label values); is it the right label table?",
                              label_map_name, table_name, histogram.size()));
  if (!report.unmapped_label_voxels.empty() && !ignore_unmapped) {
    std::string list;
    std::int64_t unmapped = 0;
    int shown = 0;
    for (const auto& [label, n] : report.unmapped_label_voxels) {
      unmapped += n;
      if (shown++ < 12) list += (list.empty() ? "" : ", ") + std::to_string(label);
    }
    if (shown > 12) list += ", ...";
    throw pipeline::InputError(fmt::format(
        "{}: {} label values ({}) are not in the label table {} ({} voxels, {:.1f}% of the "
        "labelled voxels): this label map does not match the table. Map them in the table, or "
        "pass --ignore-unmapped (pipeline.toml: [stages.segment.parameters] ignore_unmapped = "
        "true) to treat them as outside",
        label_map_name, report.unmapped_label_voxels.size(), list, table_name, unmapped,
        100.0 * unmapped / std::max<std::int64_t>(1, labelled)));
  }
  LabelImage out;
  out.geometry = raw.geometry;
  out.voxels.resize(raw.voxels.size());
  for (std::size_t v = 0; v < raw.voxels.size(); ++v) {
    const auto it = canonical_of.find(raw.voxels[v]);
    out.voxels[v] = it == canonical_of.end() ? 0 : it->second;
  }
  return out;
}

LabelImage clean_label_map(const LabelImage& canonical, const OrganTable& organs,
                           const CleaningOptions& options, CleaningReport& report) {
  LabelImage image = canonical;
  const int adipose = id_or(organs, "adipose", -1);
  const int rectal_wall = id_or(organs, "rectal_wall", -1);
  std::set<int> present(image.voxels.begin(), image.voxels.end());
  present.erase(0);
  for (const Organ& organ : organs.organs())
    if (!present.count(organ.id)) report.absent_in_input.push_back(organ.name);

  // A partial segmentation (no surrounding tissue): surround what is there with a box of adipose.
  if (adipose > 0 && !present.count(adipose) && options.complete_partial) {
    std::vector<bool> labelled(image.voxels.size());
    for (std::size_t v = 0; v < labelled.size(); ++v) labelled[v] = image.voxels[v] != 0;
    std::array<std::int64_t, 3> first{}, last{};
    bounding_box(image.geometry, labelled, first, last);
    // Why within the input's extent: beyond it the image says nothing, and tissue added there
    // would put the model outside the label map's world box (a TotalSegmentator crop that cuts
    // its organs at the first and last slices reached 15 mm beyond it).
    for (int a = 0; a < 3; ++a) {
      const auto margin = static_cast<std::int64_t>(
          std::ceil(options.margin_mm / image.geometry.spacing_mm[a] - 1e-9));
      first[a] = std::max<std::int64_t>(0, first[a] - margin);
      last[a] = std::min<std::int64_t>(image.geometry.dims[a] - 1, last[a] + margin);
    }
    image = reframe(image, first, last, 0);
    const std::vector<bool> lumen =
        present.count(rectal_wall) ? in_plane_lumen(image, rectal_wall)
                                   : std::vector<bool>(image.voxels.size(), false);
    for (std::size_t v = 0; v < image.voxels.size(); ++v) {
      if (image.voxels[v] != 0) continue;
      if (lumen[v]) {
        ++report.lumen_voxels_kept;
      } else {
        image.voxels[v] = adipose;
        ++report.surrounding_voxels_added;
      }
    }
    report.completed_partial = true;
    report.box_first = first;
    report.box_last = last;
    present.insert(adipose);
  }

  // Per organ: largest component, holes, optional closing. Adipose (surrounding tissue) may be
  // in several pockets between organs; those are kept.
  const std::int32_t replacement = present.count(adipose) ? adipose : 0;
  for (const Organ& organ : organs.organs()) {
    if (!present.count(organ.id)) continue;
    OrganCleaning cleaning;
    cleaning.id = organ.id;
    cleaning.name = organ.name;
    if (organ.id == adipose) {
      const Components c = connected_components(image.geometry, mask_of(image, adipose));
      cleaning.components.components_found = static_cast<std::int64_t>(c.sizes.size());
      report.organs.push_back(cleaning);
      continue;
    }
    cleaning.components = keep_largest_component(image, organ.id, replacement);
    // The rectal lumen (0) inside the wall is anatomy, not a hole.
    const std::vector<std::int32_t> fillable =
        organ.id == rectal_wall ? std::vector<std::int32_t>{adipose}
                                : std::vector<std::int32_t>{0, adipose};
    cleaning.holes_filled = fill_holes(image, organ.id, fillable);
    if (options.closing_radius_voxels > 0 && adipose > 0)
      cleaning.closing_voxels = close_label(image, organ.id, options.closing_radius_voxels, adipose);
    report.organs.push_back(cleaning);
  }
  // Before the void filling: a piece that sat in an enclosed void of the body is then filled
  // like that void. Smoothing, void filling and gap closing never join two pieces again (0 is
  // frozen, voids take the one piece around them, gaps only relabel foreground).
  report.detached = keep_body(image, organs);
  if (options.smoothing_iterations > 0) majority_smooth(image, options.smoothing_iterations, {0});
  report.enclosed_void_voxels_filled = fill_enclosed_voids(image, 0, rectal_wall);
  if (options.close_gap_voxels > 0 && adipose > 0)
    report.thin_gap_voxels_closed = close_thin_gaps(image, adipose, options.close_gap_voxels);
  const std::set<int> final_ids(image.voxels.begin(), image.voxels.end());
  for (const Organ& organ : organs.organs())
    if (!final_ids.count(organ.id)) report.absent_organs.push_back(organ.name);
  return image;
}

LabelImage sample_labels_onto(const LabelImage& source, const ImageGeometry& target,
                              std::int32_t outside) {
  LabelImage out;
  out.geometry = target;
  out.voxels.assign(static_cast<std::size_t>(target.voxel_count()), outside);
  const Eigen::Matrix4d world_to_source = source.geometry.voxel_to_world.inverse();
  const Eigen::Matrix4d target_to_source = world_to_source * target.voxel_to_world;
  for (std::int64_t k = 0; k < target.dims[2]; ++k)
    for (std::int64_t j = 0; j < target.dims[1]; ++j)
      for (std::int64_t i = 0; i < target.dims[0]; ++i) {
        const Eigen::Vector4d s = target_to_source * Eigen::Vector4d(i, j, k, 1.0);
        const std::int64_t si = std::llround(s.x()), sj = std::llround(s.y()), sk = std::llround(s.z());
        if (si < 0 || sj < 0 || sk < 0 || si >= source.geometry.dims[0] ||
            sj >= source.geometry.dims[1] || sk >= source.geometry.dims[2])
          continue;
        out.voxels[target.index(i, j, k)] = source.at(si, sj, sk);
      }
  return out;
}

nlohmann::json summarize_organs(const LabelImage& image, const OrganTable& organs,
                                const LabelImage* truth) {
  nlohmann::json result = nlohmann::json::object();
  const ImageGeometry& g = image.geometry;
  for (const Organ& organ : organs.organs()) {
    const std::vector<bool> mask = mask_of(image, organ.id);
    std::array<std::int64_t, 3> first{}, last{};
    if (!bounding_box(g, mask, first, last)) continue;
    const std::int64_t voxels = std::count(mask.begin(), mask.end(), true);
    Eigen::Vector3d world_min = Eigen::Vector3d::Constant(1e300), world_max = -world_min;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d p = g.world_point(static_cast<double>(corner & 1 ? last[0] : first[0]),
                                              static_cast<double>(corner & 2 ? last[1] : first[1]),
                                              static_cast<double>(corner & 4 ? last[2] : first[2]));
      world_min = world_min.cwiseMin(p);
      world_max = world_max.cwiseMax(p);
    }
    nlohmann::json entry = {
        {"id", organ.id},
        {"kind", organ.kind == OrganKind::soft ? "soft" : "rigid"},
        {"voxel_count", voxels},
        {"volume_mm3", voxels * g.voxel_volume_mm3()},
        {"bounding_box_world_mm",
         {{"min", {world_min.x(), world_min.y(), world_min.z()}},
          {"max", {world_max.x(), world_max.y(), world_max.z()}},
          {"note", "voxel centres; RAS+ mm"}}}};
    if (truth != nullptr) {
      std::int64_t both = 0, in_truth = 0;
      for (std::size_t v = 0; v < mask.size(); ++v) {
        const bool t = truth->voxels[v] == organ.id;
        in_truth += t;
        both += t && mask[v];
      }
      entry["dice"] = in_truth + voxels > 0 ? 2.0 * both / static_cast<double>(in_truth + voxels) : 1.0;
      entry["truth_voxel_count"] = in_truth;
    }
    result[organ.name] = entry;
  }
  return result;
}

nlohmann::json to_json(const CleaningReport& report) {
  nlohmann::json organs = nlohmann::json::object();
  for (const OrganCleaning& c : report.organs)
    organs[c.name] = {{"components_found", c.components.components_found},
                      {"components_dropped", c.components.components_dropped},
                      {"dropped_voxels", c.components.dropped_voxels},
                      {"holes_filled_voxels", c.holes_filled},
                      {"closing_voxels", c.closing_voxels}};
  nlohmann::json j = {{"organs", organs},
                      {"absent_organs", report.absent_organs},
                      {"absent_in_input", report.absent_in_input},
                      {"completed_partial_segmentation", report.completed_partial},
                      {"enclosed_void_voxels_filled", report.enclosed_void_voxels_filled},
                      {"thin_gap_voxels_closed", report.thin_gap_voxels_closed},
                      {"detached_pieces_removed",
                       {{"count", report.detached.count},
                        {"voxels", report.detached.voxels},
                        {"volume_cm3", report.detached.volume_mm3 / 1000.0},
                        {"organs", report.detached.organs}}}};
  if (report.completed_partial) {
    j["surrounding_tissue_box_voxel_first"] = report.box_first;
    j["surrounding_tissue_box_voxel_last"] = report.box_last;
    j["surrounding_tissue_voxels_added"] = report.surrounding_voxels_added;
    j["lumen_voxels_kept"] = report.lumen_voxels_kept;
  }
  return j;
}

std::string detached_pieces_warning(const CleaningReport& report) {
  const DetachedPieces& d = report.detached;
  if (d.count == 0) return "";
  std::string organs;
  for (const std::string& name : d.organs) organs += (organs.empty() ? "" : ", ") + name;
  return fmt::format("prostasim-segment: warning: removed {} piece{} of the label map detached from "
                     "the body ({} voxels, {:.2f} cm^3; labels {}): nothing would hold them in a "
                     "simulation\n",
                     d.count, d.count == 1 ? "" : "s", d.voxels, d.volume_mm3 / 1000.0, organs);
}

nlohmann::json to_json(const MappingReport& report) {
  nlohmann::json unmapped = nlohmann::json::object();
  for (const auto& [label, n] : report.unmapped_label_voxels) unmapped[std::to_string(label)] = n;
  return {{"labels_present", report.labels_present},
          {"mapped_voxels", report.mapped_voxels},
          {"unmapped_label_voxels", unmapped}};
}

}  // namespace prostasim::segmentation
