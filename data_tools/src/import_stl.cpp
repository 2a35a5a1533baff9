// STL importer, ascii and binary. Binary is recognised by its size
// (80-byte header + uint32 count + 50 bytes per triangle), never by the
// "solid" prefix: many binary exporters start their header with "solid"
// (e.g. SolidWorks), and an ascii file cannot match the size by accident
// (its bytes 80..83 read as a count of ~5e8). Reference: the 3D Systems
// "StereoLithography Interface Specification" (1989), and the binary layout
// as documented by every STL reader since.
#include "import_internal.hpp"

#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>

namespace data_tools::import_detail {

namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i]))) return false;
  return true;
}

void parse_binary(const std::string& file, std::span<const uint8_t> bytes, uint32_t n, ParsedMesh& mesh,
                  ImportSink& sink) {
  mesh.positions.resize(size_t(n) * 9);
  mesh.indices.resize(size_t(n) * 3);
  ProgressThrottle progress(sink);
  const std::string short_name = std::filesystem::path(file).filename().string();
  for (uint32_t t = 0; t < n; ++t) {
    if ((t & 0xffff) == 0 && progress.due())
      progress(short_name + ": triangle " + std::to_string(t) + "/" + std::to_string(n));
    // normal (12 bytes), three vertices (36), attribute byte count (2)
    const uint8_t* p = bytes.data() + 84 + size_t(t) * 50 + 12;
    for (int k = 0; k < 9; ++k) {
      uint8_t b[4];
      std::memcpy(b, p + 4 * k, 4);
      if constexpr (std::endian::native == std::endian::big) {  // the format is little-endian
        std::swap(b[0], b[3]);
        std::swap(b[1], b[2]);
      }
      float f;
      std::memcpy(&f, b, 4);
      if (!std::isfinite(f))
        fail(file, "triangle " + std::to_string(t) + " vertex " + std::to_string(k / 3) + " is not finite");
      mesh.positions[size_t(t) * 9 + k] = f;
    }
    for (int k = 0; k < 3; ++k) mesh.indices[size_t(t) * 3 + k] = t * 3 + k;
  }
}

void parse_ascii(const std::string& file, std::string_view text, ParsedMesh& mesh, ImportSink& sink) {
  // Token stream: solid <name...> { facet normal x y z  outer loop
  // vertex x y z (x3)  endloop endfacet } endsolid <name...>, possibly
  // several solids. Vertices are collected per facet; a facet with more
  // than three is fan-triangulated, fewer is an error.
  size_t pos = 0, line = 1;
  auto next = [&](std::string_view& tok) {
    while (pos < text.size() && is_space(text[pos])) {
      if (text[pos] == '\n') ++line;
      ++pos;
    }
    if (pos == text.size()) return false;
    size_t b = pos;
    while (pos < text.size() && !is_space(text[pos])) ++pos;
    tok = text.substr(b, pos - b);
    return true;
  };
  auto skip_line = [&] {
    while (pos < text.size() && text[pos] != '\n') ++pos;
  };
  ProgressThrottle progress(sink);
  const std::string short_name = std::filesystem::path(file).filename().string();
  std::vector<uint32_t> polygon;
  bool in_facet = false;
  size_t facet_line = 0, facets = 0;
  std::string_view tok;
  while (next(tok)) {
    if (iequals(tok, "solid") || iequals(tok, "endsolid")) {
      skip_line();  // the name runs to the end of the line
    } else if (iequals(tok, "facet")) {
      if (in_facet) fail(file, "line " + std::to_string(line) + ": 'facet' inside a facet (missing endfacet)");
      in_facet = true;
      facet_line = line;
      polygon.clear();
      skip_line();  // "normal nx ny nz": the normal is recomputed downstream
    } else if (iequals(tok, "vertex")) {
      if (!in_facet) fail(file, "line " + std::to_string(line) + ": 'vertex' outside a facet");
      float f[3];
      for (float& c : f) {
        double d = 0;
        if (!next(tok) || !parse_double(tok, d))
          fail(file, "line " + std::to_string(line) + ": vertex needs 3 numbers" +
                         (tok.empty() ? std::string() : ", got " + quote_token(tok)));
        c = static_cast<float>(d);
        if (!std::isfinite(c)) fail(file, "line " + std::to_string(line) + ": vertex coordinate is not finite");
      }
      if (mesh.positions.size() / 3 >= 0xFFFFFFFEull) fail(file, "more than 2^32-2 vertices");
      polygon.push_back(static_cast<uint32_t>(mesh.positions.size() / 3));
      mesh.positions.insert(mesh.positions.end(), f, f + 3);
    } else if (iequals(tok, "endfacet")) {
      if (!in_facet) fail(file, "line " + std::to_string(line) + ": 'endfacet' without 'facet'");
      if (polygon.size() < 3)
        fail(file, "facet at line " + std::to_string(facet_line) + " has " + std::to_string(polygon.size()) +
                       " vertices (need 3)");
      fan_triangulate(polygon, mesh.indices);
      in_facet = false;
      if ((++facets & 0xfff) == 0 && progress.due())
        progress(short_name + ": " + std::to_string(pos * 100 / text.size()) + "% read");
    } else if (iequals(tok, "outer")) {
      if (!next(tok) || !iequals(tok, "loop"))
        fail(file, "line " + std::to_string(line) + ": expected 'outer loop'");
    } else if (iequals(tok, "endloop")) {
      // nothing
    } else {
      fail(file, "line " + std::to_string(line) + ": unexpected " + quote_token(tok) + " in an ascii STL");
    }
  }
  if (in_facet) fail(file, "facet at line " + std::to_string(facet_line) + " has no endfacet (truncated file)");
}

}  // namespace

void parse_stl(const std::string& file, const std::string& default_name, std::span<const uint8_t> bytes,
               ImportSink& sink) {
  ParsedMesh mesh;
  const uint32_t n = bytes.size() >= 84 ? (uint32_t(bytes[80]) | uint32_t(bytes[81]) << 8 |
                                           uint32_t(bytes[82]) << 16 | uint32_t(bytes[83]) << 24)
                                        : 0;
  if (bytes.size() >= 84 && bytes.size() == 84 + uint64_t(n) * 50) {
    parse_binary(file, bytes, n, mesh, sink);
  } else {
    const std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    size_t b = 0;
    while (b < text.size() && is_space(text[b])) ++b;
    if (!iequals(text.substr(b, 5), "solid")) {
      if (bytes.size() < 84) fail(file, "not an STL file: " + std::to_string(bytes.size()) + " bytes, no 'solid'");
      fail(file, "not an ascii STL (no 'solid') and not a binary one: its header counts " + std::to_string(n) +
                     " triangles = " + std::to_string(84 + uint64_t(n) * 50) + " bytes, the file has " +
                     std::to_string(bytes.size()));
    }
    if (std::memchr(bytes.data(), 0, bytes.size()))
      fail(file, "starts with 'solid' but contains NUL bytes and its size (" + std::to_string(bytes.size()) +
                     ") does not match its binary triangle count " + std::to_string(n) +
                     " (truncated binary STL?)");
    parse_ascii(file, text, mesh, sink);
  }
  if (mesh.indices.empty()) return;
  weld_identical_vertices(mesh);
  sink.add_object(default_name, mesh);
}

}  // namespace data_tools::import_detail
