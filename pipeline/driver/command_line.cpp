#include "command_line.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "prostasim/pipeline/stage.hpp"

namespace prostasim::driver {
using nlohmann::json;

namespace {

// Raised inside an optional group when it names something the stage does not have.
struct MissingName {
  std::string what;
};

void append_options(const json& parameters, const std::string& style,
                    std::vector<std::string>& argv) {
  for (auto it = parameters.begin(); it != parameters.end(); ++it) {
    const std::string option = option_name(it.key(), style);
    if (it->is_boolean()) {
      // A switch: present when true, absent when false (CLI11 flags work this way).
      if (it->get<bool>()) argv.push_back(option);
    } else if (it->is_array()) {
      argv.push_back(option);
      for (const json& element : *it) argv.push_back(parameter_text(element));
    } else {
      argv.push_back(option);
      argv.push_back(parameter_text(*it));
    }
  }
}

void append_files(const std::map<std::string, std::string>& files, const std::string& style,
                  std::vector<std::string>& argv) {
  for (const auto& [name, path] : files) {
    argv.push_back(option_name(name, style));
    argv.push_back(path);
  }
}

std::string expand_piece(const StageSpec& stage, const std::string& piece) {
  std::string out;
  for (size_t i = 0; i < piece.size();) {
    if (piece.compare(i, 2, "{{") == 0) {
      out += '{';
      i += 2;
      continue;
    }
    if (piece.compare(i, 2, "}}") == 0) {
      out += '}';
      i += 2;
      continue;
    }
    if (piece[i] != '{') {
      out += piece[i++];
      continue;
    }
    const size_t close = piece.find('}', i);
    if (close == std::string::npos)
      throw PipelineError(
          fmt::format("stage {}: unclosed '{{' in argument \"{}\"", stage.name, piece));
    const std::string token = piece.substr(i + 1, close - i - 1);
    i = close + 1;
    auto lookup = [&](const std::map<std::string, std::string>& files, const std::string& key,
                      const char* kind) {
      auto found = files.find(key);
      if (found == files.end()) throw MissingName{fmt::format("{} {}", kind, key)};
      return found->second;
    };
    if (token == "case") {
      // Stages run inside the case folder, so "." keeps command lines (and exports) portable.
      out += ".";
    } else if (token == "data") {
      out += pipeline::data_dir();
    } else if (token == "stage") {
      out += stage.name;
    } else if (token.rfind("in.", 0) == 0) {
      out += lookup(stage.inputs, token.substr(3), "input");
    } else if (token.rfind("out.", 0) == 0) {
      out += lookup(stage.outputs, token.substr(4), "output");
    } else if (token.rfind("param.", 0) == 0) {
      const std::string key = token.substr(6);
      if (!stage.parameters.contains(key)) throw MissingName{"parameter " + key};
      out += parameter_text(stage.parameters.at(key));
    } else {
      throw PipelineError(fmt::format(
          "stage {}: unknown token {{{}}} in argument \"{}\" (known: case, data, stage, "
          "in.NAME, out.NAME, param.NAME, inputs, outputs, params)",
          stage.name, token, piece));
    }
  }
  return out;
}

}  // namespace

std::string parameter_text(const json& value) {
  if (value.is_string()) return value.get<std::string>();
  return value.dump();
}

std::string option_name(const std::string& key, const std::string& style) {
  std::string name = key;
  if (style == "kebab") std::replace(name.begin(), name.end(), '_', '-');
  return (name.size() == 1 ? "-" : "--") + name;
}

std::vector<std::string> expand_command(const StageSpec& stage) {
  std::vector<std::string> argv{stage.executable_path.string()};
  for (const ArgTemplate& element : stage.args) {
    std::vector<std::string> expanded;
    try {
      for (const std::string& piece : element.pieces) {
        if (piece == "{inputs}") {
          append_files(stage.inputs, stage.option_style, expanded);
        } else if (piece == "{outputs}") {
          append_files(stage.outputs, stage.option_style, expanded);
        } else if (piece == "{params}") {
          append_options(stage.parameters, stage.option_style, expanded);
        } else {
          expanded.push_back(expand_piece(stage, piece));
        }
      }
    } catch (const MissingName& missing) {
      if (element.optional_group) continue;
      throw PipelineError(fmt::format(
          "stage {}: its args name {}, which the stage does not declare (put the argument in "
          "an optional group [\"--opt\", \"{{...}}\"] if it may be absent)",
          stage.name, missing.what));
    }
    argv.insert(argv.end(), expanded.begin(), expanded.end());
  }
  return argv;
}

std::string shell_quote(const std::string& argument) {
  const bool plain = !argument.empty() && std::all_of(argument.begin(), argument.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || std::string("-_./=:,+@%").find(c) !=
                                                              std::string::npos;
  });
  if (plain) return argument;
  std::string out = "'";
  for (char c : argument) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

std::string shell_join(const std::vector<std::string>& argv) {
  std::string out;
  for (const auto& argument : argv) {
    if (!out.empty()) out += ' ';
    out += shell_quote(argument);
  }
  return out;
}

}  // namespace prostasim::driver
