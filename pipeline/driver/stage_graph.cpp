#include "stage_graph.hpp"

#include <algorithm>
#include <filesystem>
#include <functional>

#include <fmt/format.h>

namespace prostasim::driver {
namespace fs = std::filesystem;

namespace {
// True when `inner` is `outer` or lies inside the folder `outer`.
bool same_or_inside(const fs::path& inner, const fs::path& outer) {
  auto i = inner.begin();
  for (auto o = outer.begin(); o != outer.end(); ++o, ++i) {
    if (o->empty()) continue;  // trailing slash of "surfaces/"
    if (i == inner.end() || *i != *o) return false;
  }
  return true;
}
}  // namespace

std::string producer_of(const PipelineSpec& spec, const std::string& declared_path) {
  const fs::path wanted = spec.resolve(declared_path);
  for (const auto& stage : spec.stages)
    for (const auto& [name, path] : stage.outputs)
      if (same_or_inside(wanted, spec.resolve(path))) return stage.name;
  return "";
}

std::map<std::string, std::set<std::string>> direct_upstream(const PipelineSpec& spec) {
  std::map<std::string, std::set<std::string>> upstream;
  for (const auto& stage : spec.stages) {
    auto& mine = upstream[stage.name];
    for (const auto& [name, path] : stage.inputs) {
      const std::string producer = producer_of(spec, path);
      if (!producer.empty()) mine.insert(producer);
    }
  }
  return upstream;
}

void check_graph(const PipelineSpec& spec) {
  // One writer per path: otherwise "who is out of date" has no answer.
  std::vector<std::pair<fs::path, std::string>> written;
  for (const auto& stage : spec.stages)
    for (const auto& [name, path] : stage.outputs) {
      const fs::path resolved = spec.resolve(path);
      for (const auto& [other_path, other_stage] : written)
        if (same_or_inside(resolved, other_path) || same_or_inside(other_path, resolved))
          throw PipelineError(fmt::format("stages {} and {} both write {}", other_stage,
                                          stage.name, path));
      written.emplace_back(resolved, stage.name);
    }

  for (const auto& stage : spec.stages)
    for (const auto& [name, path] : stage.inputs) {
      const std::string producer = producer_of(spec, path);
      if (producer == stage.name)
        throw PipelineError(
            fmt::format("stage {}: input {} ({}) is also its own output", stage.name, name, path));
      if (producer.empty() && !fs::exists(spec.resolve(path)))
        throw PipelineError(fmt::format(
            "stage {}: undeclared input {} = \"{}\": no such file in the case and no stage "
            "writes it{}",
            stage.name, name, path,
            spec.disabled_stages.empty()
                ? ""
                : fmt::format(" (disabled stages: {})", fmt::join(spec.disabled_stages, ", "))));
    }

  // Cycle search: depth-first with colours, reporting the loop as a path of stage names.
  const auto upstream = direct_upstream(spec);
  std::map<std::string, int> colour;  // 0 new, 1 on the stack, 2 done
  std::vector<std::string> stack;
  std::function<void(const std::string&)> visit = [&](const std::string& name) {
    colour[name] = 1;
    stack.push_back(name);
    for (const auto& up : upstream.at(name)) {
      if (colour[up] == 1) {
        auto start = std::find(stack.begin(), stack.end(), up);
        std::vector<std::string> loop(start, stack.end());
        loop.push_back(up);
        std::reverse(loop.begin(), loop.end());  // print in data-flow direction
        throw PipelineError(
            fmt::format("the stages form a cycle: {} (each reads what the previous writes)",
                        fmt::join(loop, " -> ")));
      }
      if (colour[up] == 0) visit(up);
    }
    stack.pop_back();
    colour[name] = 2;
  };
  for (const auto& stage : spec.stages)
    if (colour[stage.name] == 0) visit(stage.name);
}

std::vector<std::string> plan_order(const PipelineSpec& spec,
                                    const std::vector<std::string>& wanted) {
  const auto upstream = direct_upstream(spec);
  std::set<std::string> selected;
  std::function<void(const std::string&)> select = [&](const std::string& name) {
    if (!selected.insert(name).second) return;
    for (const auto& up : upstream.at(name)) select(up);
  };
  if (wanted.empty()) {
    for (const auto& stage : spec.stages) selected.insert(stage.name);
  } else {
    for (const auto& name : wanted) {
      if (!spec.find(name)) {
        std::vector<std::string> names;
        for (const auto& stage : spec.stages) names.push_back(stage.name);
        const bool disabled = std::find(spec.disabled_stages.begin(), spec.disabled_stages.end(),
                                        name) != spec.disabled_stages.end();
        throw PipelineError(disabled ? fmt::format("stage {} is disabled in this case", name)
                                     : fmt::format("no stage named {} (stages: {})", name,
                                                   fmt::join(names, ", ")));
      }
      select(name);
    }
  }
  // Kahn's algorithm, smallest name first among the ready ones, so the order is stable.
  std::vector<std::string> order;
  std::set<std::string> done;
  while (order.size() < selected.size()) {
    const size_t before = order.size();
    for (const auto& name : selected) {
      if (done.count(name)) continue;
      const auto& ups = upstream.at(name);
      if (std::all_of(ups.begin(), ups.end(), [&](const std::string& u) { return done.count(u); })) {
        order.push_back(name);
        done.insert(name);
        break;
      }
    }
    if (order.size() == before) throw PipelineError("the stages form a cycle");
  }
  return order;
}

std::set<std::string> downstream_of(const PipelineSpec& spec, const std::string& name) {
  const auto upstream = direct_upstream(spec);
  std::set<std::string> result;
  bool grew = true;
  while (grew) {
    grew = false;
    for (const auto& [stage, ups] : upstream) {
      if (result.count(stage)) continue;
      for (const auto& up : ups)
        if (up == name || result.count(up)) {
          result.insert(stage);
          grew = true;
          break;
        }
    }
  }
  return result;
}

}  // namespace prostasim::driver
