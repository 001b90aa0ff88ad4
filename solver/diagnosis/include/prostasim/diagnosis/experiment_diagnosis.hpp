#pragma once
// The two experiments diagnosed end to end, as prostasim-diagnose runs them: read and check the
// measured data, the model and the scenario (nothing is written before everything is checked),
// analyse the residuals, name the effect (screen, fit, held-out prediction, information
// criteria), write the corrected model (and scenario) and rerun it from its files, then write
// diagnosis.json, diagnosis.txt and the figures into out_dir. Progress goes to stdout as the
// stage's numbered steps 2 to 6.
#include <string>

#include "prostasim/diagnosis/diagnosis.hpp"
#include "prostasim/diagnosis/experiment_case.hpp"
#include "prostasim/diagnosis/model_floor.hpp"

namespace prostasim::diagnosis {

// The indentation: camera markers (and the guide's load cell).
struct IndentationDiagnosisInputs {
  ExperimentCaseOptions case_options;
  std::string measured_markers, measured_force, out_dir;
  DiagnosisOptions options;
  bool figures = true;
  ModelFloorOptions floor;  // the model's own discretisation error in the error model (model_floor.hpp)
};
void diagnose_indentation_experiment(IndentationDiagnosisInputs inputs);

// The insertion: the ultrasound tip (and markers and the device's axial force during it).
struct InsertionDiagnosisInputs {
  ExperimentCaseOptions case_options;
  std::string measured_tip, measured_markers, measured_force, out_dir;
  DiagnosisOptions options;
  bool figures = true;
  ModelFloorOptions floor;
};
void diagnose_insertion_experiment(InsertionDiagnosisInputs inputs);

}  // namespace prostasim::diagnosis
