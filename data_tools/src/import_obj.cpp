// Wavefront OBJ importer: `v` and `f` (with v, v/vt, v//vn, v/vt/vn forms,
// negative = relative indices), polygons fan-triangulated, `o`/`g` start
// objects. Everything else (vt, vn, materials, smoothing groups, free-form
// geometry) is irrelevant to a distance field and skipped; `l`/`p` are
// counted. Reference: Wavefront "Object Files (.obj)", Advanced Visualizer
// manual, appendix B1 (as mirrored by paulbourke.net/dataformats/obj).
#include "import_internal.hpp"

#include <cmath>
#include <cstring>
#include <unordered_map>

namespace data_tools::import_detail {

namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// Splits `line` into whitespace-separated tokens, one at a time.
struct Tokens {
  std::string_view rest;
  bool next(std::string_view& tok) {
    size_t i = 0;
    while (i < rest.size() && is_space(rest[i])) ++i;
    if (i == rest.size()) return false;
    size_t j = i;
    while (j < rest.size() && !is_space(rest[j])) ++j;
    tok = rest.substr(i, j - i);
    rest.remove_prefix(j);
    return true;
  }
  std::string_view trimmed_rest() const {
    size_t b = 0, e = rest.size();
    while (b < e && is_space(rest[b])) ++b;
    while (e > b && is_space(rest[e - 1])) --e;
    return rest.substr(b, e - b);
  }
};

}  // namespace

void parse_obj(const std::string& file, const std::string& default_name, std::span<const uint8_t> bytes,
               ImportSink& sink) {
  if (bytes.size() >= 2 && ((bytes[0] == 0xFE && bytes[1] == 0xFF) || (bytes[0] == 0xFF && bytes[1] == 0xFE)))
    fail(file, "UTF-16 text (byte-order mark); OBJ must be ASCII/UTF-8");
  if (const void* nul = bytes.empty() ? nullptr : std::memchr(bytes.data(), 0, bytes.size()))
    fail(file, "NUL byte at offset " + std::to_string(static_cast<const uint8_t*>(nul) - bytes.data()) +
                   ": binary data, not an OBJ text file");
  std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 byte-order mark

  struct Group {
    std::string name;
    std::vector<uint32_t> indices;  // into `vertices`
  };
  std::vector<Group> groups;
  std::unordered_map<std::string, size_t> group_of;
  std::string current = default_name;
  size_t current_group = SIZE_MAX;  // created at the first face
  std::vector<float> vertices;
  std::vector<uint32_t> polygon;
  uint64_t skipped_statements = 0;
  ProgressThrottle progress(sink);
  const std::string short_name = std::filesystem::path(file).filename().string();

  size_t pos = 0, line_no = 0;
  std::string joined;  // only used for lines continued with a backslash
  while (pos < text.size()) {
    // One logical line; a trailing '\' joins the next physical line.
    size_t first_line = line_no + 1;
    std::string_view line;
    joined.clear();
    bool continued = false;
    do {
      size_t end = text.find('\n', pos);
      if (end == std::string_view::npos) end = text.size();
      std::string_view phys = text.substr(pos, end - pos);
      pos = end + 1;
      ++line_no;
      size_t e = phys.size();
      while (e > 0 && is_space(phys[e - 1])) --e;
      continued = e > 0 && phys[e - 1] == '\\';
      if (continued || !joined.empty()) {
        joined.append(phys.substr(0, continued ? e - 1 : phys.size()));
        joined.push_back(' ');
        line = joined;
      } else {
        line = phys;
      }
    } while (continued && pos < text.size());
    if (progress.due())
      progress(short_name + ": " + std::to_string(text.empty() ? 100 : pos * 100 / text.size()) + "% read");

    Tokens tok{line};
    std::string_view kw;
    if (!tok.next(kw) || kw[0] == '#') continue;
    auto where = [&] { return "line " + std::to_string(first_line); };

    if (kw == "v") {
      double xyz[3];
      for (double& d : xyz) {
        std::string_view t;
        if (!tok.next(t)) fail(file, where() + ": vertex needs 3 coordinates");
        if (!parse_double(t, d)) fail(file, where() + ": bad number " + quote_token(t));
      }
      float f[3] = {float(xyz[0]), float(xyz[1]), float(xyz[2])};
      for (float c : f)
        if (!std::isfinite(c)) fail(file, where() + ": vertex coordinate is not finite");
      if (vertices.size() / 3 >= 0xFFFFFFFEull) fail(file, where() + ": more than 2^32-2 vertices");
      vertices.insert(vertices.end(), f, f + 3);
    } else if (kw == "f" || kw == "fo") {
      polygon.clear();
      const int64_t nv = static_cast<int64_t>(vertices.size() / 3);
      std::string_view t;
      while (tok.next(t)) {
        const std::string_view ref = t.substr(0, t.find('/'));  // v[/vt[/vn]]: the position
        int64_t idx = 0;
        if (!parse_int64(ref, idx)) fail(file, where() + ": bad vertex reference " + quote_token(t));
        // 1-based; negative counts back from the latest vertex (-1 = last).
        const int64_t resolved = idx < 0 ? nv + idx : idx - 1;
        if (idx == 0 || resolved < 0 || resolved >= nv)
          fail(file, where() + ": vertex index " + std::to_string(idx) + " out of range (" + std::to_string(nv) +
                         " vertices defined so far)");
        polygon.push_back(static_cast<uint32_t>(resolved));
      }
      if (polygon.size() < 3)
        fail(file, where() + ": face with " + std::to_string(polygon.size()) + " vertices (need at least 3)");
      if (current_group == SIZE_MAX) {
        auto [it, inserted] = group_of.try_emplace(current, groups.size());
        if (inserted) groups.push_back(Group{current, {}});
        current_group = it->second;
      }
      fan_triangulate(polygon, groups[current_group].indices);
    } else if (kw == "o" || kw == "g") {
      std::string_view name = tok.trimmed_rest();
      current = name.empty() ? default_name : std::string(name);
      current_group = SIZE_MAX;
    } else if (kw == "l" || kw == "p") {
      ++skipped_statements;
    }
    // vt vn vp usemtl mtllib s cstype curv surf ...: nothing for geometry.
  }
  if (skipped_statements) {
    sink.skipped_primitives += skipped_statements;
    sink.notes.push_back(std::to_string(skipped_statements) + " line/point statements (l, p) skipped");
  }

  // One object per group, vertices compacted to those the group uses.
  std::vector<uint32_t> remap(vertices.size() / 3, UINT32_MAX);
  for (Group& g : groups) {
    ParsedMesh mesh;
    std::vector<uint32_t> used;
    mesh.indices.reserve(g.indices.size());
    for (uint32_t v : g.indices) {
      if (remap[v] == UINT32_MAX) {
        remap[v] = static_cast<uint32_t>(used.size());
        used.push_back(v);
        mesh.positions.insert(mesh.positions.end(), {vertices[3 * v], vertices[3 * v + 1], vertices[3 * v + 2]});
      }
      mesh.indices.push_back(remap[v]);
    }
    for (uint32_t v : used) remap[v] = UINT32_MAX;
    g.indices = {};
    sink.add_object(g.name, mesh);
  }
}

}  // namespace data_tools::import_detail
