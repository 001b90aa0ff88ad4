#pragma once
// The smallest effects the data at hand can show: for each candidate parameter, the change from
// its null value (the others at theirs) whose linearised signature against the error model (noise
// and model floor, as the screening sees them) the screening test detects with a given power.
// A diagnosis that names nothing says how large an effect could have hidden; a benchmark can tell
// drawn effects the data cannot show from ones the workflow missed.
#include <string>
#include <vector>

#include <Eigen/Core>

namespace prostasim::diagnosis {

struct EffectSpec;

struct DetectionLimit {
  std::string parameter;
  double power = 0.5;                 // the probability that the screening test detects it
  double noncentrality_needed = 0.0;  // of the deciding test (DetectionTest)
  // |theta - null| of the parameter alone; infinite when its signature is zero (it is seen only
  // with another parameter, e.g. a relaxation time whose relaxed fraction is at its null).
  double shift = 0.0;
  // null - shift and null + shift, NaN where they leave the documented range (not detectable that
  // way within it).
  double lower_value = 0.0;
  double upper_value = 0.0;
};

// Noncentrality at which a chi-square test with `dof` degrees of freedom at level `alpha` has the
// given power (0 < alpha < power < 1).
double noncentrality_for_power(int dof, double alpha, double power);

// The test that decides whether an effect is seen: its degrees of freedom and level.
struct DetectionTest {
  int dof = 1;
  double alpha = 0.01;
};

// One entry per parameter of `candidate` and per power, parameters in order. `noncentrality_per_unit`
// holds, per parameter, the squared norm of its weighted signature per unit change squared (projected
// against what is fitted, as the screening does): |d(prediction / sigma) / d(parameter)|^2.
std::vector<DetectionLimit> detection_limits(const Eigen::VectorXd& noncentrality_per_unit, const EffectSpec& candidate,
                                             const DetectionTest& test, const std::vector<double>& powers);

}  // namespace prostasim::diagnosis
