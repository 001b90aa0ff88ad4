#pragma once
// The six organs of the canonical label table (data/organs.csv's ids and kinds), for tests that
// build label maps in memory.
#include "prostasim/segmentation/organ_table.hpp"

namespace prostasim::testing {

inline segmentation::OrganTable canonical_organs() {
  segmentation::OrganTable t;
  t.add({1, "adipose", segmentation::OrganKind::soft});
  t.add({2, "prostate", segmentation::OrganKind::soft});
  t.add({3, "bladder", segmentation::OrganKind::soft});
  t.add({4, "rectal_wall", segmentation::OrganKind::soft});
  t.add({5, "pubic_bone", segmentation::OrganKind::rigid});
  t.add({6, "spine", segmentation::OrganKind::rigid});
  return t;
}

}  // namespace prostasim::testing
