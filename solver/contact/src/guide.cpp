#include "prostasim/contact/guide.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "prostasim/pipeline/csv_table.hpp"
#include "prostasim/pipeline/errors.hpp"

namespace prostasim::contact {

void GuideGeometry::validate(const std::string& what) {
  PROSTASIM_CHECK(std::isfinite(radius_mm) && radius_mm > 0.0, pipeline::InputError,
                  fmt::format("{}: guide radius_mm must be positive (got {})", what, radius_mm));
  PROSTASIM_CHECK(std::isfinite(length_mm) && length_mm >= radius_mm, pipeline::InputError,
                  fmt::format("{}: guide length_mm ({}) must be at least its radius ({})", what,
                              length_mm, radius_mm));
  PROSTASIM_CHECK(axis.allFinite() && axis.norm() > 1e-12, pipeline::InputError,
                  fmt::format("{}: guide axis must be a non-zero vector", what));
  PROSTASIM_CHECK(tip_mm.allFinite(), pipeline::InputError, fmt::format("{}: guide tip_mm is not finite", what));
  axis.normalize();
}

GuideDistance guide_signed_distance(const GuideGeometry& guide, const Eigen::Vector3d& offset_mm,
                                    const Eigen::Vector3d& point) {
  const Eigen::Vector3d centre = guide.tip_centre_mm() + offset_mm;
  const Eigen::Vector3d d = point - centre;
  const double axial = d.dot(guide.axis);
  GuideDistance out;
  // Behind the hemisphere centre the guide is a cylinder (unbounded toward and past the base).
  const Eigen::Vector3d radial = axial > 0.0 ? d : Eigen::Vector3d(d - axial * guide.axis);
  const double r = radial.norm();
  out.signed_distance_mm = r - guide.radius_mm;
  if (r > 1e-12) {
    out.normal = radial / r;
  } else {
    // On the axis: any direction normal to it (or the axis itself at the hemisphere centre).
    const Eigen::Vector3d any = std::abs(guide.axis.x()) < 0.9 ? Eigen::Vector3d::UnitX()
                                                               : Eigen::Vector3d::UnitY();
    out.normal = axial > 0.0 ? guide.axis : guide.axis.cross(any).normalized();
  }
  return out;
}

GuideTrajectory GuideTrajectory::ramp(double distance_mm, double speed_mm_s, double start_time_s) {
  PROSTASIM_CHECK(std::isfinite(distance_mm), pipeline::InputError, "guide travel must be finite");
  PROSTASIM_CHECK(std::isfinite(speed_mm_s) && speed_mm_s > 0.0, pipeline::InputError,
                  fmt::format("guide speed_mm_s must be positive (got {})", speed_mm_s));
  PROSTASIM_CHECK(std::isfinite(start_time_s) && start_time_s >= 0.0, pipeline::InputError,
                  "guide start_time_s must be non-negative");
  GuideTrajectory t;
  const double duration = std::abs(distance_mm) / speed_mm_s;
  t.time_s_ = {start_time_s, start_time_s + std::max(duration, 1e-12)};
  t.displacement_mm_ = {0.0, distance_mm};
  return t;
}

GuideTrajectory GuideTrajectory::from_samples(std::vector<double> time_s,
                                              std::vector<double> displacement_mm,
                                              const std::string& source) {
  PROSTASIM_CHECK(time_s.size() == displacement_mm.size(), pipeline::InternalError,
                  "trajectory times and displacements differ in count");
  PROSTASIM_CHECK(!time_s.empty(), pipeline::InputError, fmt::format("{}: trajectory has no samples", source));
  for (std::size_t i = 0; i < time_s.size(); ++i) {
    PROSTASIM_CHECK(std::isfinite(time_s[i]) && std::isfinite(displacement_mm[i]), pipeline::InputError,
                    fmt::format("{}: trajectory sample {} is not finite", source, i + 1));
    PROSTASIM_CHECK(i == 0 || time_s[i] > time_s[i - 1], pipeline::InputError,
                    fmt::format("{}: trajectory time is not increasing at sample {} ({} s after {} s)",
                                source, i + 1, time_s[i], time_s[i - 1]));
  }
  GuideTrajectory t;
  t.time_s_ = std::move(time_s);
  t.displacement_mm_ = std::move(displacement_mm);
  return t;
}

GuideTrajectory GuideTrajectory::read_csv(const std::filesystem::path& path) {
  const pipeline::CsvTable table = pipeline::CsvTable::read(path);
  table.require_columns({"time_s", "displacement_mm"});
  std::vector<double> time, displacement;
  for (std::size_t r = 0; r < table.row_count(); ++r) {
    time.push_back(table.number(r, "time_s"));
    displacement.push_back(table.number(r, "displacement_mm"));
  }
  return from_samples(std::move(time), std::move(displacement), path.string());
}

double GuideTrajectory::displacement_mm(double time_s) const {
  if (time_s <= time_s_.front()) return displacement_mm_.front();
  if (time_s >= time_s_.back()) return displacement_mm_.back();
  const auto it = std::upper_bound(time_s_.begin(), time_s_.end(), time_s);
  const std::size_t i = static_cast<std::size_t>(it - time_s_.begin());
  const double a = (time_s - time_s_[i - 1]) / (time_s_[i] - time_s_[i - 1]);
  return (1.0 - a) * displacement_mm_[i - 1] + a * displacement_mm_[i];
}

double GuideTrajectory::max_abs_displacement_mm() const {
  double m = 0.0;
  for (double d : displacement_mm_) m = std::max(m, std::abs(d));
  return m;
}

}  // namespace prostasim::contact
