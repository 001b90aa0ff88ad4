#pragma once
// Organs and the label values that stand for them.
//
// ProstaSim knows a fixed set of canonical organs (data/organs.csv: id, organ, kind, where kind is
// soft or rigid). A user's label map comes with a label table (CSV: label,organ) mapping their label
// values to canonical organ names; several labels may map to one organ (prostate zones).
// prostasim-segment writes the cleaned label map with canonical ids, so every later stage reads
// canonical ids and data/organs.csv semantics.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace prostasim::segmentation {

enum class OrganKind { soft, rigid };

struct Organ {
  int id = 0;            // canonical label value in cleaned label maps and on mesh elements
  std::string name;      // snake_case: prostate, bladder, rectal_wall, pubic_bone, spine, adipose
  OrganKind kind = OrganKind::soft;
};

class OrganTable {
 public:
  // Reads a CSV with header "id,organ,kind". Throws InputError naming the file and line.
  static OrganTable read_csv(const std::filesystem::path& path);
  void write_csv(const std::filesystem::path& path) const;  // atomic

  const std::vector<Organ>& organs() const { return organs_; }
  const Organ* find_by_id(int id) const;
  const Organ* find_by_name(const std::string& name) const;
  void add(Organ organ);

 private:
  std::vector<Organ> organs_;
};

// A user's label map legend: label value -> canonical organ name (CSV header "label,organ").
struct LabelMapping {
  std::map<int, std::string> organ_of_label;
  static LabelMapping read_csv(const std::filesystem::path& path);
};

}  // namespace prostasim::segmentation
