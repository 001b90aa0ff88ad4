#include "prostasim/solver/material.hpp"

#include <algorithm>
#include <cmath>

#include "csv_rows.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim {

double Material::lame_lambda_kpa() const {
  const double nu = poisson_ratio;
  return young_modulus_kpa * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
}

double Material::lame_mu_kpa() const { return young_modulus_kpa / (2.0 * (1.0 + poisson_ratio)); }

void Material::validate(const std::string& what) const {
  if (!(young_modulus_kpa > 0.0) || !std::isfinite(young_modulus_kpa))
    throw InputError(what + ": young_modulus_kpa must be positive, got " +
                     std::to_string(young_modulus_kpa));
  if (!(poisson_ratio > -1.0 && poisson_ratio < 0.5))
    throw InputError(what + ": poisson_ratio must lie in (-1, 0.5), got " +
                     std::to_string(poisson_ratio));
  if (!(density_kg_m3 > 0.0) || !std::isfinite(density_kg_m3))
    throw InputError(what + ": density_kg_m3 must be positive, got " +
                     std::to_string(density_kg_m3));
}

double young_modulus_from_shear_wave_kpa(double shear_wave_speed_m_s, double density_kg_m3,
                                         double poisson_ratio) {
  return 2.0 * density_kg_m3 * shear_wave_speed_m_s * shear_wave_speed_m_s *
         (1.0 + poisson_ratio) / 1000.0;
}

std::map<std::string, Material> read_material_table(const std::filesystem::path& path) {
  const csv::Table table = csv::read_table(path);
  const int organ = table.column("organ");
  const int young = table.column("young_modulus_kpa");
  const int poisson = table.column("poisson_ratio");
  const int density = table.column("density_kg_m3");
  const int source = table.column("source");
  if (organ < 0 || young < 0 || poisson < 0 || density < 0)
    throw InputError(path.string() +
                     ": header must contain organ,young_modulus_kpa,poisson_ratio,density_kg_m3");
  std::map<std::string, Material> materials;
  for (const auto& row : table.rows) {
    const std::string where = path.string() + ":" + std::to_string(row.line);
    if (static_cast<int>(row.fields.size()) < static_cast<int>(table.header.size()) &&
        static_cast<int>(row.fields.size()) <= std::max({organ, young, poisson, density}))
      throw InputError(where + ": expected " + std::to_string(table.header.size()) + " fields");
    Material m;
    m.young_modulus_kpa = csv::parse_double(row.fields[young], path, row.line, "young_modulus_kpa");
    m.poisson_ratio = csv::parse_double(row.fields[poisson], path, row.line, "poisson_ratio");
    m.density_kg_m3 = csv::parse_double(row.fields[density], path, row.line, "density_kg_m3");
    m.source = (source >= 0 && source < static_cast<int>(row.fields.size()))
                   ? row.fields[source]
                   : path.filename().string();
    const std::string& name = row.fields[organ];
    if (name.empty()) throw InputError(where + ": empty organ name");
    m.validate(where + " (" + name + ")");
    if (!materials.emplace(name, m).second)
      throw InputError(where + ": organ " + name + " listed twice");
  }
  return materials;
}

std::map<std::string, double> read_shear_wave_speeds(const std::filesystem::path& path) {
  const csv::Table table = csv::read_table(path);
  const int organ = table.column("organ");
  const int speed = table.column("shear_wave_speed_m_s");
  if (organ < 0 || speed < 0)
    throw InputError(path.string() + ": header must contain organ,shear_wave_speed_m_s");
  std::map<std::string, double> speeds;
  for (const auto& row : table.rows) {
    const std::string where = path.string() + ":" + std::to_string(row.line);
    if (static_cast<int>(row.fields.size()) <= std::max(organ, speed))
      throw InputError(where + ": expected organ,shear_wave_speed_m_s");
    const double c = csv::parse_double(row.fields[speed], path, row.line, "shear_wave_speed_m_s");
    if (!(c > 0.0)) throw InputError(where + ": shear_wave_speed_m_s must be positive");
    if (!speeds.emplace(row.fields[organ], c).second)
      throw InputError(where + ": organ " + row.fields[organ] + " listed twice");
  }
  return speeds;
}

}  // namespace prostasim
