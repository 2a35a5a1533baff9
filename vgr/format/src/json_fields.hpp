// vgr/src/json_fields.hpp — the error convention of every package file
// reader (scene.json, motion and deformable files): each failure names the
// file and the JSON path ("scene.json: chunks[3].bounds: min > max") and
// throws PackageError; nothing asserts on file bytes (CONTRIBUTING.md). Internal.
#pragma once

#include <vgr/format/package.hpp>

#include <nlohmann/json.hpp>

#include <string>

namespace vgr::detail {

struct JsonFields {
  const std::string& file;

  [[noreturn]] void fail(const std::string& where, const std::string& what) const {
    throw PackageError(file + ": " + where + ": " + what);
  }
  const nlohmann::json& field(const nlohmann::json& obj, const char* key, const std::string& where) const {
    if (!obj.is_object()) fail(where, "expected an object");
    auto it = obj.find(key);
    if (it == obj.end()) fail(where, std::string("missing field '") + key + "'");
    return *it;
  }
};

}  // namespace vgr::detail
