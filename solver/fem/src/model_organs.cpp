#include "prostasim/fem/model_organs.hpp"

#include <algorithm>
#include <iostream>
#include <limits>
#include <set>

#include <fmt/format.h>

#include "prostasim/pipeline/errors.hpp"

namespace prostasim::fem {

void add_organ_models(Model& model, const meshing::TetMesh& mesh, const meshing::NodeSets& sets, const segmentation::OrganTable& organs,
                      const std::map<std::string, Material>& table, const std::map<std::string, double>& speeds,
                      const OrganTableSources& sources) {
  std::set<int> present(mesh.tet_organ.begin(), mesh.tet_organ.end());
  for (int id : present) {
    const segmentation::Organ* organ = organs.find_by_id(id);
    PROSTASIM_CHECK(organ != nullptr, pipeline::InputError,
                    fmt::format("{}: organ id {} of the mesh is not in {}", sources.mesh, id, sources.organs));
    OrganModel entry;
    entry.id = id;
    entry.name = organ->name;
    entry.rigid = organ->kind == segmentation::OrganKind::rigid;
    if (entry.rigid) {
      model.fixed.rigid_organs.push_back(organ->name);
      if (sets.sets.count("rigid:" + organ->name)) model.fixed.node_sets.push_back("rigid:" + organ->name);
      std::cout << fmt::format("  {:<12} rigid: nodes fixed\n", organ->name);
    } else {
      const auto row = table.find(organ->name);
      const auto speed = speeds.find(organ->name);
      PROSTASIM_CHECK(row != table.end() || speed != speeds.end(), pipeline::InputError,
                      fmt::format("no material for organ '{}': add it to {}{}", organ->name, sources.materials,
                                  sources.shear_wave_speeds.empty() ? "" : " or " + sources.shear_wave_speeds));
      if (row != table.end()) entry.material = row->second;
      if (speed != speeds.end()) {
        entry.material.young_modulus_kpa = young_modulus_from_shear_wave_kpa(
            speed->second, entry.material.density_kg_m3, entry.material.poisson_ratio);
        entry.material.source = fmt::format("shear-wave speed {} m/s ({})", speed->second, sources.shear_wave_speeds);
      }
      entry.material.validate(organ->name);
      std::cout << fmt::format("  {:<12} E {:.4g} kPa, nu {:.4g}, rho {:.4g} kg/m^3 ({}){}\n", organ->name,
                               entry.material.young_modulus_kpa, entry.material.poisson_ratio,
                               entry.material.density_kg_m3, entry.material.source,
                               entry.material.law ? fmt::format(", law {}", to_string(*entry.material.law)) : "");
    }
    model.organs.push_back(entry);
  }
}

void fix_anterior_quarter_without_bones(Model& model, const meshing::TetMesh& mesh, const meshing::NodeSets& sets) {
  // A segmentation without bones (a prostate-only mask in a margin box) would float freely:
  // hold its outer boundary's anterior quarter, where the pubic bone holds the pelvis, and
  // leave the posterior side free for the guide and the needle.
  if (model.fixed.rigid_organs.empty() && sets.sets.count("outer_boundary")) {
    double y_min = std::numeric_limits<double>::infinity(), y_max = -y_min;
    for (const auto& node : mesh.nodes) {
      y_min = std::min(y_min, node.y());
      y_max = std::max(y_max, node.y());
    }
    const double threshold = y_max - 0.25 * (y_max - y_min);
    for (int node : sets.sets.at("outer_boundary"))
      if (mesh.nodes[static_cast<std::size_t>(node)].y() >= threshold) model.fixed.nodes.push_back(node);
    std::cout << fmt::format("  no rigid organ: {} outer-boundary nodes of the anterior quarter "
                             "(y >= {:.1f} mm) fixed\n",
                             model.fixed.nodes.size(), threshold);
  }
}

}  // namespace prostasim::fem
