// client/bcf.hpp — clearance findings as BCF (BIM Collaboration Format,
// buildingSMART BCF-XML 2.1 and 3.0), the file review tools and issue
// trackers import (docs/architecture.md §10):
//
//   bcf.version                 the version
//   <topic guid>/markup.bcf     title (names and distance), status, labels,
//                               creation date and author, description
//   <topic guid>/viewpoint.bcfv perspective camera looking at the witness
//                               segment, the two objects as selected
//                               components, the segment as a BCF line
//   <topic guid>/snapshot.png   the server's distance image of that view
//                               with the witness segment drawn
//
// Coordinates: BCF viewpoints are in the model's (IFC) frame, metres, +Z up;
// the scene package is +Y up, so points and directions are written as
// (x, -z, y) — the inverse of the importers' Z-up to Y-up turn.
// GUIDs are derived from the objects' names, so a later export of the same
// finding updates the same topic in a tracker instead of adding one.
#pragma once

#include <client/clearance_findings.hpp>
#include <client/client.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace client {

enum class BcfVersion { V2_1, V3_0 };

struct BcfComponent {
  std::string ifc_guid;               // empty when the object has none
  std::string authoring_tool_id;      // the object's name
};

struct BcfCamera {                    // package frame (+Y up); written in the BCF frame
  protocol::Vec3 position{}, direction{}, up{};
  float fov_y_deg = 60.0f;
  float aspect = 4.0f / 3.0f;
};

struct BcfTopic {
  std::string guid, viewpoint_guid;
  std::string title, description;
  std::string status;                 // Open | Active | Closed
  std::string topic_type = "Clearance";
  std::vector<std::string> labels;
  std::vector<BcfComponent> components;
  BcfCamera camera;
  std::vector<std::pair<protocol::Vec3, protocol::Vec3>> lines;  // witness segments (package frame)
  std::vector<uint8_t> snapshot_png;  // empty: no snapshot
};

// A GUID (8-4-4-4-12 hex, version 4 layout) derived from `key`.
std::string guid_from(const std::string& key);

// Writes the topics into a BCF zip at `file` (via a temporary + rename).
// creation_date: ISO 8601 (xs:dateTime). Throws client::Error(Io) naming the
// file.
void write_bcf(const std::filesystem::path& file, const std::vector<BcfTopic>& topics, BcfVersion version,
               const std::string& creation_date, const std::string& author = "ssdf-client");

struct BcfExportOptions {
  BcfVersion version = BcfVersion::V2_1;
  bool per_pair = false;              // one topic per finding instead of per group
  size_t max_topics = 200;            // the closest first; each costs a few renders
  int snapshot_width = 640, snapshot_height = 480;
  float fov_y_deg = 50.0f;
  std::string kernel = "grid";
  std::string creation_date;          // ISO 8601; empty = now (UTC)
};

// One topic per group (or per finding), viewpoints chosen where the witness
// segment is visible (probe renders from candidate directions around it) and
// snapshots rendered by the server, then write_bcf(). Resolved findings are
// topics with status Closed and no snapshot. Returns the topics written.
std::vector<BcfTopic> export_bcf(Client& client, const protocol::SceneInfo& scene, const Findings& findings,
                                 const std::filesystem::path& file, const BcfExportOptions& options,
                                 const CallOptions& call = {});

}  // namespace client
