#include "pipeline_spec.hpp"

#include <unistd.h>

#include <algorithm>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <type_traits>

#include "prostasim/pipeline/atomic_file.hpp"
#include "prostasim/pipeline/stage.hpp"
#include "toml_parser.hpp"
#include "stage_graph.hpp"

namespace prostasim::driver {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// table[key] when present, else fallback; a value of the wrong type is the file's fault
// (PipelineError naming where), not an escaping JSON type error.
template <typename T>
T value_or(const json& table, const char* key, const T& fallback, const std::string& where) {
  if (!table.contains(key)) return fallback;
  const json& value = table.at(key);
  const bool fits = std::is_same_v<T, bool> ? value.is_boolean() : value.is_string();
  if (!fits)
    throw PipelineError(fmt::format("{}: '{}' must be {}, not {}", where, key,
                                    std::is_same_v<T, bool> ? "true or false" : "a string",
                                    value.dump()));
  return value.get<T>();
}

json node_to_json(const toml::node& node) {
  if (const auto* table = node.as_table()) {
    json out = json::object();
    for (const auto& [key, value] : *table) out[std::string(key.str())] = node_to_json(value);
    return out;
  }
  if (const auto* array = node.as_array()) {
    json out = json::array();
    for (const auto& value : *array) out.push_back(node_to_json(value));
    return out;
  }
  if (const auto* value = node.as_string()) return value->get();
  if (const auto* value = node.as_integer()) return value->get();
  if (const auto* value = node.as_floating_point()) return value->get();
  if (const auto* value = node.as_boolean()) return value->get();
  // Dates and times have no use in a pipeline file; keep their text so they still show up.
  std::ostringstream text;
  if (const auto* value = node.as_date()) text << *value;
  else if (const auto* value = node.as_time()) text << *value;
  else if (const auto* value = node.as_date_time()) text << *value;
  return text.str();
}

const std::set<std::string> kTopLevelKeys = {"use_defaults", "bin_dir", "option_style",
                                             "stages", "description"};
const std::set<std::string> kStageKeys = {"executable", "inputs",  "outputs",      "parameters",
                                          "args",       "enabled", "option_style", "description"};

std::string expand_location(const std::string& declared, const fs::path& case_dir) {
  std::string out;
  for (size_t i = 0; i < declared.size();) {
    if (declared.compare(i, 6, "{data}") == 0) {
      out += pipeline::data_dir();
      i += 6;
    } else if (declared.compare(i, 6, "{case}") == 0) {
      out += case_dir.string();
      i += 6;
    } else {
      out += declared[i++];
    }
  }
  return out;
}

std::map<std::string, std::string> read_files_table(const json& stage, const std::string& key,
                                                    const std::string& stage_name,
                                                    const fs::path& case_dir) {
  std::map<std::string, std::string> files;
  if (!stage.contains(key)) return files;
  const json& table = stage.at(key);
  if (!table.is_object())
    throw PipelineError(fmt::format("stage {}: '{}' must be a table of name = \"path\"",
                                    stage_name, key));
  for (auto it = table.begin(); it != table.end(); ++it) {
    // `name = false` in a case file drops an entry inherited from the defaults.
    if (it->is_boolean() && !it->get<bool>()) continue;
    if (!it->is_string() || it->get<std::string>().empty())
      throw PipelineError(fmt::format("stage {}: {}.{} must be a non-empty path string",
                                      stage_name, key, it.key()));
    files[it.key()] = expand_location(it->get<std::string>(), case_dir);
  }
  return files;
}

std::vector<ArgTemplate> read_args(const json& stage, const std::string& stage_name) {
  std::vector<ArgTemplate> args;
  if (!stage.contains("args")) {
    // Without a template the convention is: every input, output and parameter as --name value.
    for (const char* token : {"{inputs}", "{outputs}", "{params}"}) args.push_back({{token}, false});
    return args;
  }
  const json& list = stage.at("args");
  if (!list.is_array())
    throw PipelineError(fmt::format("stage {}: 'args' must be an array of strings", stage_name));
  for (const json& element : list) {
    if (element.is_string()) {
      args.push_back({{element.get<std::string>()}, false});
    } else if (element.is_array()) {
      ArgTemplate group{{}, true};
      for (const json& piece : element) {
        if (!piece.is_string())
          throw PipelineError(
              fmt::format("stage {}: an optional group in 'args' must hold strings", stage_name));
        group.pieces.push_back(piece.get<std::string>());
      }
      args.push_back(group);
    } else {
      throw PipelineError(fmt::format(
          "stage {}: 'args' holds {}; use strings, or arrays of strings for optional groups",
          stage_name, element.dump()));
    }
  }
  return args;
}

// A missing executable is not an error yet: `status` must still work before everything is
// built. The driver refuses to start a run whose plan needs a stage that cannot run.
fs::path resolve_executable(const std::string& declared, const fs::path& case_dir,
                            const fs::path& bin_dir, std::string& problem) {
  const std::string expanded = expand_location(declared, case_dir);
  fs::path path = expanded.find('/') == std::string::npos ? bin_dir / expanded
                                                          : fs::path(expanded);
  if (path.is_relative()) path = case_dir / path;
  path = path.lexically_normal();
  if (!fs::is_regular_file(path))
    problem = fmt::format("executable {} not found (looked for {}); build it, or set bin_dir",
                          declared, path.string());
  else if (::access(path.c_str(), X_OK) != 0)
    problem = fmt::format("executable {} is not executable", path.string());
  return path;
}

bool valid_name(const std::string& name) {
  return !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
}

}  // namespace

const StageSpec* PipelineSpec::find(const std::string& name) const {
  for (const auto& stage : stages)
    if (stage.name == name) return &stage;
  return nullptr;
}

fs::path PipelineSpec::resolve(const std::string& declared) const {
  fs::path path(declared);
  if (path.is_relative()) path = case_dir / path;
  return path.lexically_normal();
}

json toml_to_json(const std::string& text, const std::string& source_name) {
  try {
    toml::table table = toml::parse(text, source_name);
    return node_to_json(table);
  } catch (const toml::parse_error& e) {
    const auto& where = e.source().begin;
    throw PipelineError(fmt::format("{}:{}:{}: not valid TOML: {}", source_name, where.line,
                                    where.column, e.description()));
  }
}

void merge_json(json& base, const json& override_value) {
  if (!base.is_object() || !override_value.is_object()) {
    base = override_value;
    return;
  }
  for (auto it = override_value.begin(); it != override_value.end(); ++it) {
    if (base.contains(it.key()) && base[it.key()].is_object() && it->is_object())
      merge_json(base[it.key()], *it);
    else
      base[it.key()] = *it;
  }
}

PipelineSpec build_pipeline(const json& merged, const fs::path& case_dir, const fs::path& bin_dir) {
  PipelineSpec spec;
  spec.case_dir = case_dir;
  spec.bin_dir = bin_dir;
  for (auto it = merged.begin(); it != merged.end(); ++it)
    if (!kTopLevelKeys.count(it.key()))
      throw PipelineError(fmt::format("pipeline file: unknown top-level key '{}' (known: "
                                      "use_defaults, bin_dir, option_style, stages)",
                                      it.key()));
  const std::string default_style =
      value_or(merged, "option_style", std::string("kebab"), "pipeline file");
  if (!merged.contains("stages") || !merged.at("stages").is_object() ||
      merged.at("stages").empty())
    throw PipelineError("pipeline file declares no [stages.NAME] tables");

  for (auto it = merged.at("stages").begin(); it != merged.at("stages").end(); ++it) {
    const std::string& name = it.key();
    const json& stage = *it;
    if (!valid_name(name))
      throw PipelineError(fmt::format("stage name '{}': use letters, digits, _ and -", name));
    if (!stage.is_object())
      throw PipelineError(fmt::format("stage {}: must be a table", name));
    for (auto key = stage.begin(); key != stage.end(); ++key)
      if (!kStageKeys.count(key.key()))
        throw PipelineError(fmt::format(
            "stage {}: unknown key '{}' (known: executable, inputs, outputs, parameters, args, "
            "enabled, option_style, description)",
            name, key.key()));
    StageSpec s;
    s.name = name;
    s.enabled = value_or(stage, "enabled", true, "stage " + name);
    if (!s.enabled) {
      spec.disabled_stages.push_back(name);
      continue;
    }
    s.description = value_or(stage, "description", std::string(), "stage " + name);
    if (!stage.contains("executable") || !stage.at("executable").is_string())
      throw PipelineError(fmt::format("stage {}: 'executable' is missing", name));
    s.executable = stage.at("executable").get<std::string>();
    s.executable_path = resolve_executable(s.executable, case_dir, bin_dir, s.executable_problem);
    s.inputs = read_files_table(stage, "inputs", name, case_dir);
    s.outputs = read_files_table(stage, "outputs", name, case_dir);
    if (s.outputs.empty())
      throw PipelineError(fmt::format(
          "stage {}: declares no outputs, so the driver could never tell it is done", name));
    if (stage.contains("parameters")) {
      if (!stage.at("parameters").is_object())
        throw PipelineError(fmt::format("stage {}: 'parameters' must be a table", name));
      s.parameters = stage.at("parameters");
      for (auto p = s.parameters.begin(); p != s.parameters.end(); ++p)
        if (p->is_object())
          throw PipelineError(fmt::format(
              "stage {}: parameter {} is a table; parameters are numbers, strings, booleans "
              "or arrays",
              name, p.key()));
    }
    s.args = read_args(stage, name);
    s.option_style = value_or(stage, "option_style", default_style, "stage " + name);
    if (s.option_style != "kebab" && s.option_style != "snake")
      throw PipelineError(
          fmt::format("stage {}: option_style must be \"kebab\" or \"snake\"", name));
    spec.stages.push_back(std::move(s));
  }
  std::sort(spec.stages.begin(), spec.stages.end(),
            [](const StageSpec& a, const StageSpec& b) { return a.name < b.name; });
  return spec;
}

PipelineSpec load_pipeline(const fs::path& case_dir_in, const fs::path& default_bin_dir,
                           const std::string& bin_dir_override) {
  std::error_code ec;
  const fs::path case_dir = fs::weakly_canonical(fs::absolute(case_dir_in), ec);
  if (!fs::is_directory(case_dir))
    throw PipelineError(fmt::format("case folder {} does not exist (make one with prostasim init)",
                                    case_dir_in.string()));
  const fs::path case_file = case_dir / "pipeline.toml";
  if (!fs::is_regular_file(case_file))
    throw PipelineError(fmt::format(
        "{} not found: is {} a case? (make one with prostasim init)", case_file.string(),
        case_dir.string()));
  const json case_json = toml_to_json(pipeline::read_text_file(case_file), case_file.string());

  json merged = json::object();
  std::vector<fs::path> sources;
  if (value_or(case_json, "use_defaults", true, case_file.string())) {
    const fs::path defaults = fs::path(pipeline::data_dir()) / "pipeline" / "default.toml";
    if (!fs::is_regular_file(defaults))
      throw PipelineError(fmt::format("default pipeline {} not found (PROSTASIM_DATA_DIR?)",
                                      defaults.string()));
    merged = toml_to_json(pipeline::read_text_file(defaults), defaults.string());
    sources.push_back(defaults);
  }
  merge_json(merged, case_json);
  sources.push_back(case_file);

  fs::path bin_dir = default_bin_dir;
  if (!bin_dir_override.empty()) {
    bin_dir = bin_dir_override;
  } else if (merged.contains("bin_dir") && merged.at("bin_dir").is_string() &&
             !merged.at("bin_dir").get<std::string>().empty()) {
    bin_dir = expand_location(merged.at("bin_dir").get<std::string>(), case_dir);
  }
  if (bin_dir.is_relative()) bin_dir = case_dir / bin_dir;
  bin_dir = bin_dir.lexically_normal();

  PipelineSpec spec = build_pipeline(merged, case_dir, bin_dir);
  spec.sources = sources;
  check_graph(spec);
  return spec;
}

}  // namespace prostasim::driver
