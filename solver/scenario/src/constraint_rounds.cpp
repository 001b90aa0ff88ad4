#include "prostasim/scenario/constraint_rounds.hpp"

namespace prostasim::scenario {

std::string to_string(RoundAcceleration acceleration) {
  return acceleration == RoundAcceleration::aitken ? "aitken" : "none";
}

bool round_acceleration_from_string(const std::string& text, RoundAcceleration& acceleration) {
  if (text == "aitken") acceleration = RoundAcceleration::aitken;
  else if (text == "none") acceleration = RoundAcceleration::none;
  else return false;
  return true;
}

}  // namespace prostasim::scenario
