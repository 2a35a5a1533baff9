#include <data_tools/check.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>

namespace data_tools {

namespace fs = std::filesystem;

CheckReport check_package(const fs::path& dir, const std::function<void(uint32_t, uint32_t)>& progress) {
  vgr::Package pkg = vgr::Package::open(dir);
  const vgr::Manifest& m = pkg.manifest();
  CheckReport report;
  const uint32_t total = static_cast<uint32_t>(m.chunks.size());
  for (uint32_t i = 0; i < total; ++i) {
    vgr::ChunkMesh mesh = pkg.load_chunk(i);  // decode + verify against the table
    const vgr::ChunkInfo& c = m.chunks[i];
    const vgr::ObjectInfo& o = m.objects[c.object_id - 1];
    float slack = c.max_error_m + 1e-5f * std::max(1.0f, glm::length(o.bounds.extent()));
    if (!o.bounds.contains(c.bounds.transformed(o.transform), slack))
      throw vgr::PackageError((dir / vgr::kManifestName).string() + ": objects[" + std::to_string(o.id - 1) +
                              "].bounds do not contain chunk " + std::to_string(i));
    report.chunks++;
    report.triangles += mesh.triangle_count();
    report.bytes += c.bytes;
    if (progress) progress(i + 1, total);
  }
  for (const vgr::HierarchyNode& n : m.hierarchy)
    if (n.leaf())
      for (uint32_t k = n.first; k < n.first + n.count; ++k) {
        const vgr::ChunkInfo& c = m.chunks[m.leaf_chunks[k]];
        float slack = c.max_error_m + 1e-5f * std::max(1.0f, glm::length(n.bounds.extent()));
        if (!n.bounds.contains(c.bounds.transformed(m.objects[c.object_id - 1].transform), slack))
          throw vgr::PackageError((dir / vgr::kManifestName).string() + ": hierarchy leaf does not contain chunk " +
                                  std::to_string(c.index));
      }
  auto require_file = [&](const std::string& rel, const std::string& field) {
    std::error_code ec;
    if (!fs::is_regular_file(dir / rel, ec))
      throw vgr::PackageError((dir / rel).string() + ": missing (referenced by " + field + ")");
    report.extra_files++;
  };
  for (const vgr::ObjectInfo& o : m.objects) {
    std::string w = "objects[" + std::to_string(o.id - 1) + "]";
    if (!o.deformable.empty()) require_file(o.deformable, w + ".deformable");
    if (!o.motion.empty()) require_file(o.motion, w + ".motion");
  }
  if (!m.distance_grid.empty()) require_file(m.distance_grid, "distance_grid");
  if (report.triangles != m.triangles)
    throw vgr::PackageError((dir / vgr::kManifestName).string() + ": triangles field disagrees with the chunks");
  return report;
}

std::string info_json(const vgr::Manifest& m) {
  using nlohmann::json;
  auto box = [](const vgr::Aabb& b) {
    return json::array({json::array({b.min.x, b.min.y, b.min.z}), json::array({b.max.x, b.max.y, b.max.z})});
  };
  json objects = json::array();
  for (const vgr::ObjectInfo& o : m.objects) {
    json j = {{"id", o.id},
              {"name", o.name},
              {"kind", vgr::to_string(o.kind)},
              {"triangles", o.triangles},
              {"bounds", box(o.bounds)}};
    // Source identifiers (vgr::ObjectSource), present only when known.
    if (!o.source.id.empty()) j["source_id"] = o.source.id;
    if (!o.source.name.empty()) j["source_name"] = o.source.name;
    if (!o.source.cls.empty()) j["source_class"] = o.source.cls;
    if (!o.source.path.empty()) j["source_path"] = o.source.path;
    objects.push_back(std::move(j));
  }
  json doc = {{"objects", std::move(objects)},
              {"chunks", m.chunks.size()},
              {"triangles", m.triangles},
              {"bounds", box(m.bounds)},
              {"format_version", m.format_version},
              {"generator", m.generator},
              {"max_error_m", m.max_error_m},
              {"dropped_degenerate_triangles", m.dropped_degenerate_triangles},
              {"tessellation_error_m", m.tessellation_error_m},
              {"up_axis_conversion", vgr::to_string(m.up_axis_conversion)}};
  if (!m.source_format.empty()) doc["source_format"] = m.source_format;
  if (!m.source_units.empty()) doc["source_units"] = m.source_units;
  return doc.dump(2);
}

std::string info_text(const std::string& dir, const vgr::Manifest& m) {
  std::string out;
  char line[512];
  std::snprintf(line, sizeof line, "%s: %zu objects, %zu chunks, %llu triangles, bounds [%.3f %.3f %.3f]..[%.3f %.3f %.3f] m\n",
                dir.c_str(), m.objects.size(), m.chunks.size(), (unsigned long long)m.triangles, m.bounds.min.x,
                m.bounds.min.y, m.bounds.min.z, m.bounds.max.x, m.bounds.max.y, m.bounds.max.z);
  out += line;
  if (!m.source_format.empty() || m.tessellation_error_m > 0 || m.up_axis_conversion != vgr::UpAxisConversion::None) {
    out += "  source: " + (m.source_format.empty() ? std::string("?") : m.source_format);
    if (!m.source_units.empty()) out += ", units " + m.source_units + " (converted to metres)";
    out += m.up_axis_conversion == vgr::UpAxisConversion::ZUpToYUp ? ", +Z up turned to +Y up (x, y, z) -> (x, z, -y)"
                                                                    : ", axes kept (+Y up)";
    out += "\n";
  }
  std::snprintf(line, sizeof line, "  error: tessellation %.4g mm + quantisation %.4g mm\n",
                double(m.tessellation_error_m) * 1e3, double(m.max_error_m) * 1e3);
  out += line;
  for (const vgr::ObjectInfo& o : m.objects) {
    std::snprintf(line, sizeof line, "  %4u %-10s %10llu tris  ", o.id, vgr::to_string(o.kind),
                  (unsigned long long)o.triangles);
    out += line + o.name;
    if (!o.source.empty()) {
      out += "  [";
      std::string sep;
      for (const std::string* f : {&o.source.cls, &o.source.id, &o.source.path})
        if (!f->empty()) {
          out += sep + (f == &o.source.path ? "in " : "") + *f;
          sep = " ";
        }
      out += "]";
    }
    out += "\n";
  }
  return out;
}

}  // namespace data_tools
