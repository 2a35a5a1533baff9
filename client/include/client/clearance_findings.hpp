// client/clearance_findings.hpp — the model-wide clearance report as a
// reviewer reads it (docs/architecture.md §10): the server's pairs with the
// objects' names, grouped where their witness midpoints lie together, with a
// status against the previous run, as clearance.json and clearance.csv.
//
//   groups    single linkage: two findings whose witness midpoints lie within
//             the grouping radius are in one group (transitively); a group is
//             named after the objects its findings share
//   statuses  against a previous clearance.json, by the pair's object names
//             (ids are not stable across re-imports; names are): present
//             before and now "active", only now "new", only before
//             "resolved" (carried with its old figures)
#pragma once

#include <protocol/messages.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace client {

struct Finding {
  uint32_t a = 0, b = 0;              // object ids, a < b
  std::string name_a, name_b;
  std::string source_a, source_b;     // the source model's ids (IFC GlobalId, STEP product path), "" unknown
  float distance_m = 0.0f;
  protocol::Vec3 witness_a{}, witness_b{};  // closest points on a and on b (world, metres)
  std::string kind = "clearance";     // clearance | touching | hard
  int group = -1;                     // index into Findings::groups; -1 for resolved findings
  std::string status = "new";         // new | active | resolved
};

struct FindingGroup {
  int id = 0;                         // 1.. in order of the closest finding
  std::string name;
  std::vector<uint32_t> objects;      // every object of its findings, ascending
  std::vector<size_t> findings;       // indices into Findings::findings
  float min_distance_m = 0.0f;
  protocol::Vec3 center{};            // mean of the witness midpoints
};

struct Findings {
  float threshold_m = 0.0f, touching_m = 0.0f;
  float group_radius_m = 0.0f;
  bool complete = true;
  bool cancelled = false;
  float error_bound_m = 0.0f;
  std::string stats_json;             // the server's analysis figures
  std::vector<Finding> findings;      // by distance, then (a, b); resolved ones last
  std::vector<FindingGroup> groups;
};

// The server's result with names from the scene, grouped.
Findings make_findings(const protocol::ClearanceResult& result, const protocol::SceneInfo& scene,
                       float group_radius_m);

// Statuses against a previous clearance.json (its text). Throws
// client::Error(Usage) naming `what` when it is not a clearance report.
void apply_previous(Findings& findings, const std::string& previous_json, const std::string& what);

std::string findings_json(const Findings& findings);
std::string findings_csv(const Findings& findings);
// DIR/clearance.json and DIR/clearance.csv (temporary + rename each).
void write_findings(const std::filesystem::path& dir, const Findings& findings);

}  // namespace client
