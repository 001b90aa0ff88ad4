#pragma once
// The forward model the planner inverts: the project's needle insertion (needle_actor.hpp,
// the guide fixed against the rectal wall) in the linear quasi-static tissue condensed on first
// use (condensed_tissue.hpp). The body and the factorisation of K are made once; every run resets
// the tissue to t = 0 and keeps all response columns, so a run costs its steps and the columns
// of tissue nodes no earlier path touched. The target is a material point (embedded like a
// marker); the run reports where the tip and the target end.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "prostasim/contact/marker_embedding.hpp"
#include "prostasim/planning/insertion_plan.hpp"
#include "prostasim/scenario/scenario_model.hpp"
#include "prostasim/scenario/scenario_runner.hpp"

namespace prostasim::planning {

struct OrganClearance {
  std::string organ;
  double margin_mm = 0.0;
  double clearance_mm = 0.0;  // least distance of the cut path to the organ (< 0: inside it)
};

struct InsertionOutcome {
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();       // needle tip at the end
  Eigen::Vector3d target_mm = Eigen::Vector3d::Zero();    // the target material point at the end
  Eigen::Vector3d target_displacement_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d entry_mm = Eigen::Vector3d::Zero();     // where the needle meets the tissue
  Eigen::Vector3d tip_start_mm = Eigen::Vector3d::Zero();
  double gap_mm = 0.0;                                     // tip start to the entry
  double depth_mm = 0.0;                                   // cut length reached
  std::vector<Eigen::Vector3d> path_mm;                    // the cut path at the end (tissue moved)
  std::vector<OrganClearance> clearances;                  // one per avoided organ present
  int steps = 0;
  int unconverged_steps = 0;
  double seconds = 0.0;
  Eigen::Vector3d miss_mm() const { return tip_mm - target_mm; }
};

class PlanningForward {
 public:
  // The model's formulation must be linear (InputError otherwise). Avoided organs that the mesh
  // does not have are listed in missing_avoided_organs() (not an error: "where present").
  PlanningForward(const scenario::ScenarioModel& model, const PlanningScenario& scenario);
  ~PlanningForward();

  const GuideFrame& frame() const { return frame_; }
  const scenario::ScenarioModel& model() const { return *model_; }
  const PlanningScenario& scenario() const { return scenario_; }
  const contact::TetLocator& locator() const { return *locator_; }
  const std::vector<std::string>& missing_avoided_organs() const { return missing_avoided_; }

  // The clearance of a point to each avoided organ present (as the path's: nodes; < 0 inside).
  std::vector<OrganClearance> clearances(const std::vector<Eigen::Vector3d>& points_mm) const;
  // The gap from the plan's tip start to the tissue along its direction (no run).
  double gap_mm(const PlanVariables& plan) const;
  // One insertion. on_step (optional) sees the tissue after every step (VTU output).
  InsertionOutcome run(const PlanVariables& plan, const contact::EmbeddedPoint& target,
                       const std::function<void(double time_s, scenario::TissueBackend&)>& on_step = {});

  int runs() const { return runs_; }
  double run_seconds() const { return run_seconds_; }
  double setup_seconds() const { return setup_seconds_; }
  int response_nodes() const;  // tissue nodes with solved responses so far

 private:
  struct Tissue;
  const scenario::ScenarioModel* model_;
  PlanningScenario scenario_;
  GuideFrame frame_;
  std::unique_ptr<Tissue> tissue_;
  std::unique_ptr<contact::TetLocator> locator_;
  struct AvoidCloud {
    AvoidedOrgan organ;
    std::vector<Eigen::Vector3d> nodes_mm;
    std::unique_ptr<contact::TetLocator> inside;
  };
  std::vector<AvoidCloud> avoid_;
  std::vector<std::string> missing_avoided_;
  int runs_ = 0;
  double run_seconds_ = 0.0;
  double setup_seconds_ = 0.0;
};

}  // namespace prostasim::planning
