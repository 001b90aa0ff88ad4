#pragma once
// A model's organs and fixed nodes from the mesh and its tables (prostasim-materials): each organ
// in the mesh rigid (its nodes fixed) or soft with its material from the material table or from
// an ultrasound shear-wave speed, and, for a segmentation without bones, the anterior quarter of
// the outer boundary held in their place.
#include <map>
#include <string>

#include "prostasim/fem/material.hpp"
#include "prostasim/fem/model.hpp"
#include "prostasim/meshing/node_sets.hpp"
#include "prostasim/meshing/tet_mesh.hpp"
#include "prostasim/segmentation/organ_table.hpp"

namespace prostasim::fem {

// Where the tables came from, for the messages that name them.
struct OrganTableSources {
  std::string mesh, organs, materials, shear_wave_speeds;  // shear_wave_speeds may be empty
};

// Appends one OrganModel per organ id of the mesh to model.organs (rigid organs to
// model.fixed.rigid_organs, with their "rigid:NAME" node set when the mesh has one), printing
// one line per organ. InputError naming the file: an organ id not in the organ table, a soft
// organ with neither a material nor a shear-wave speed, an invalid material.
void add_organ_models(Model& model, const meshing::TetMesh& mesh, const meshing::NodeSets& sets, const segmentation::OrganTable& organs,
                      const std::map<std::string, Material>& table, const std::map<std::string, double>& speeds,
                      const OrganTableSources& sources);

// A segmentation without bones (a prostate-only mask in a margin box) would float freely: when
// the model has no rigid organ and the mesh an "outer_boundary" node set, the set's nodes in the
// anterior quarter (y >= y_max - (y_max - y_min) / 4, where the pubic bone holds the pelvis)
// become fixed nodes, leaving the posterior side free for the guide and the needle.
void fix_anterior_quarter_without_bones(Model& model, const meshing::TetMesh& mesh, const meshing::NodeSets& sets);

}  // namespace prostasim::fem
