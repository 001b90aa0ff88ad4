#pragma once
// The modal form of the model floor (model_floor.hpp): inside the diagnosis library only.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/model_floor.hpp"

namespace prostasim::diagnosis {

// The channel of a row ("all" when the observations name none).
std::string floor_channel_of(const Observations& observations, Eigen::Index row);

// Fills `floor`'s modes, gain, observed values and remainder sigma (floor.sigma) and adds their
// record; `floor` already holds the correction (model_null, refined_mean, difference, scale,
// offset) and a record with one entry per channel.
void make_modal_floor(ModelFloor& floor, const Observations& observations, const std::vector<Eigen::VectorXd>& refined,
                      const ModelFloorSettings& settings);

}  // namespace prostasim::diagnosis
