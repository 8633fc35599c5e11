#include "worker/pipeline/options.h"

#include <algorithm>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {
namespace {

using json = nlohmann::json;

}  // namespace

absl::Status PipelineOptions::Check() const {
  SVBRDF_RETURN_IF_ERROR(ingest.Check());
  SVBRDF_RETURN_IF_ERROR(sfm.Check());
  SVBRDF_RETURN_IF_ERROR(mvs.Check());
  return common::Annotate(svbrdf.Check(), "svbrdf");
}

std::string OptionField::DefaultText() const {
  return std::visit(
      [](auto* value) -> std::string {
        using T = std::remove_pointer_t<decltype(value)>;
        if constexpr (std::is_same_v<T, bool>) {
          return *value ? "true" : "false";
        } else if constexpr (std::is_same_v<T, std::string>) {
          return *value;
        } else {
          return absl::StrCat(*value);
        }
      },
      field);
}

std::vector<OptionField> ListOptions(PipelineOptions* options) {
  std::vector<OptionField> fields;
  internal::CollectFields("ingest", options->ingest, &fields);
  internal::CollectFields("sfm", options->sfm, &fields);
  internal::CollectFields("mvs", options->mvs, &fields);
  internal::CollectFields("svbrdf", options->svbrdf, &fields);
  return fields;
}

absl::Status ApplyConfigJson(const std::string& text, const std::string& source,
                             PipelineOptions* options) {
  json config;
  try {
    config = json::parse(text);
  } catch (const json::parse_error& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": not valid JSON (", e.what(), "); fix the syntax"));
  }
  if (!config.is_object()) {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": must be a JSON object like {\"ingest\": {...}, \"sfm\": {...}}"));
  }
  std::vector<OptionField> fields = ListOptions(options);
  std::map<std::string, OptionField*> by_key;
  std::vector<std::string> sections;
  for (OptionField& f : fields) {
    by_key[f.key] = &f;
    const std::string section = f.key.substr(0, f.key.find('.'));
    if (sections.empty() || sections.back() != section) sections.push_back(section);
  }
  for (const auto& [section, values] : config.items()) {
    if (std::find(sections.begin(), sections.end(), section) == sections.end()) {
      return absl::InvalidArgumentError(absl::StrCat(source, ": unknown section \"", section,
                                                     "\"; sections are ",
                                                     absl::StrJoin(sections, ", ")));
    }
    if (!values.is_object()) {
      return absl::InvalidArgumentError(
          absl::StrCat(source, ": \"", section, "\" must be an object of options"));
    }
    for (const auto& item : values.items()) {
      // Not a structured binding: clang (the fuzz build) refuses capturing one in a lambda.
      const nlohmann::json& value = item.value();
      const std::string key = absl::StrCat(section, ".", item.key());
      auto it = by_key.find(key);
      if (it == by_key.end()) {
        return absl::InvalidArgumentError(absl::StrCat(
            source, ": unknown option \"", key, "\"; sections are ", absl::StrJoin(sections, ", "),
            " (svbrdf-worker run --help lists every option)"));
      }
      const std::string wrong_type = absl::StrCat(source, ": \"", key, "\" must be ");
      absl::Status status = std::visit(
          [&](auto* field) -> absl::Status {
            using T = std::remove_pointer_t<decltype(field)>;
            if constexpr (std::is_same_v<T, bool>) {
              if (!value.is_boolean()) return absl::InvalidArgumentError(wrong_type + "true/false");
              *field = value.get<bool>();
            } else if constexpr (std::is_same_v<T, int>) {
              const bool fits = value.is_number_unsigned()
                                    ? value.get<uint64_t>() <= std::numeric_limits<int>::max()
                                    : value.is_number_integer() &&
                                          value.get<int64_t>() >= std::numeric_limits<int>::min() &&
                                          value.get<int64_t>() <= std::numeric_limits<int>::max();
              if (!fits) return absl::InvalidArgumentError(wrong_type + "an integer (32 bits)");
              *field = value.get<int>();
            } else if constexpr (std::is_same_v<T, uint64_t>) {
              if (!value.is_number_unsigned()) {
                return absl::InvalidArgumentError(wrong_type + "a non-negative integer");
              }
              *field = value.get<uint64_t>();
            } else if constexpr (std::is_same_v<T, double>) {
              if (!value.is_number()) return absl::InvalidArgumentError(wrong_type + "a number");
              *field = value.get<double>();
            } else {
              if (!value.is_string()) return absl::InvalidArgumentError(wrong_type + "a string");
              *field = value.get<std::string>();
            }
            return absl::OkStatus();
          },
          it->second->field);
      SVBRDF_RETURN_IF_ERROR(status);
    }
  }
  return absl::OkStatus();
}

absl::Status ApplyConfigFile(const std::string& path, PipelineOptions* options) {
  std::ifstream in(path);
  if (!in) {
    return absl::NotFoundError(
        absl::StrCat("config file ", path, " cannot be read; check the path"));
  }
  std::stringstream text;
  text << in.rdbuf();
  return ApplyConfigJson(text.str(), path, options);
}

std::string OptionsToJson(const PipelineOptions& options) {
  PipelineOptions copy = options;
  json config = json::object();
  for (const OptionField& f : ListOptions(&copy)) {
    const std::string section = f.key.substr(0, f.key.find('.'));
    const std::string name = f.key.substr(f.key.find('.') + 1);
    std::visit([&](auto* value) { config[section][name] = *value; }, f.field);
  }
  return config.dump(2);
}

}  // namespace svbrdf::worker
