// PLY importer: ascii, binary_little_endian and binary_big_endian; element
// `vertex` with scalar x, y, z of any type; element `face` with a list
// `vertex_indices` (or `vertex_index`) of any integer count/index types;
// polygons fan-triangulated; every other element and property is read past.
// Reference: Greg Turk, "The PLY Polygon File Format" (1994), and the type
// names of RPly / Blender (int8 .. float64 beside char .. double).
#include "import_internal.hpp"

#include <cmath>
#include <cstring>

namespace data_tools::import_detail {

namespace {

enum class Type { I8, U8, I16, U16, I32, U32, F32, F64 };

bool type_from_name(std::string_view n, Type& t) {
  struct Entry { const char* a; const char* b; Type t; };
  static const Entry table[] = {{"char", "int8", Type::I8},      {"uchar", "uint8", Type::U8},
                                {"short", "int16", Type::I16},   {"ushort", "uint16", Type::U16},
                                {"int", "int32", Type::I32},     {"uint", "uint32", Type::U32},
                                {"float", "float32", Type::F32}, {"double", "float64", Type::F64}};
  for (const Entry& e : table)
    if (n == e.a || n == e.b) {
      t = e.t;
      return true;
    }
  return false;
}
size_t type_size(Type t) {
  switch (t) {
    case Type::I8: case Type::U8: return 1;
    case Type::I16: case Type::U16: return 2;
    case Type::I32: case Type::U32: case Type::F32: return 4;
    case Type::F64: return 8;
  }
  return 1;
}
bool is_integer(Type t) { return t != Type::F32 && t != Type::F64; }

struct Property {
  std::string name;
  Type type = Type::F32;  // the value type (list: the item type)
  bool list = false;
  Type count_type = Type::U8;
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> props;
};

enum class PlyFormat { Ascii, BinaryLE, BinaryBE };

// Reads values one at a time from the data section, bounds-checked.
class Reader {
 public:
  Reader(const std::string& file, PlyFormat format, std::string_view data) : file_(file), format_(format), data_(data) {}

  // Next value as double. `what` names the place for messages.
  double value(Type t, const std::string& (*where)(void*), void* ctx) {
    if (format_ == PlyFormat::Ascii) {
      size_t i = pos_;
      while (i < data_.size() && is_space(data_[i])) ++i;
      size_t j = i;
      while (j < data_.size() && !is_space(data_[j])) ++j;
      if (i == j) fail(file_, where(ctx) + ": data ends early (truncated file)");
      std::string_view tok = data_.substr(i, j - i);
      pos_ = j;
      double d = 0;
      if (is_integer(t)) {
        int64_t v = 0;
        if (!parse_int64(tok, v)) fail(file_, where(ctx) + ": " + quote_token(tok) + " is not an integer");
        d = double(v);
      } else if (!parse_double(tok, d)) {
        fail(file_, where(ctx) + ": bad number " + quote_token(tok));
      }
      return d;
    }
    const size_t n = type_size(t);
    if (data_.size() - pos_ < n) fail(file_, where(ctx) + ": data ends early (truncated file)");
    uint8_t b[8];
    std::memcpy(b, data_.data() + pos_, n);
    pos_ += n;
    if (format_ == PlyFormat::BinaryBE)
      for (size_t k = 0; k < n / 2; ++k) std::swap(b[k], b[n - 1 - k]);
    switch (t) {
      case Type::I8: { int8_t v; std::memcpy(&v, b, 1); return v; }
      case Type::U8: return b[0];
      case Type::I16: { int16_t v; std::memcpy(&v, b, 2); return v; }
      case Type::U16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
      case Type::I32: { int32_t v; std::memcpy(&v, b, 4); return v; }
      case Type::U32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
      case Type::F32: { float v; std::memcpy(&v, b, 4); return v; }
      case Type::F64: { double v; std::memcpy(&v, b, 8); return v; }
    }
    return 0;
  }
  size_t remaining() const { return data_.size() - pos_; }
  size_t position() const { return pos_; }
  size_t size() const { return data_.size(); }

  static bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

 private:
  const std::string& file_;
  PlyFormat format_;
  std::string_view data_;
  size_t pos_ = 0;
};

}  // namespace

void parse_ply(const std::string& file, const std::string& default_name, std::span<const uint8_t> bytes,
               ImportSink& sink) {
  const std::string_view all(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  if (all.substr(0, 3) != "ply" || all.size() < 4 || (all[3] != '\n' && all[3] != '\r'))
    fail(file, "not a PLY file (does not start with the line 'ply')");

  // ---- header
  PlyFormat format = PlyFormat::Ascii;
  bool have_format = false;
  std::vector<Element> elements;
  size_t pos = 0, line_no = 0;
  size_t data_begin = std::string_view::npos;
  while (pos < all.size()) {
    size_t end = all.find('\n', pos);
    if (end == std::string_view::npos) end = all.size();
    std::string_view line = all.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    std::vector<std::string_view> t;
    for (size_t i = 0; i < line.size();) {
      while (i < line.size() && Reader::is_space(line[i])) ++i;
      size_t j = i;
      while (j < line.size() && !Reader::is_space(line[j])) ++j;
      if (j > i) t.push_back(line.substr(i, j - i));
      i = j;
    }
    const std::string where = "header line " + std::to_string(line_no);
    if (t.empty() || (line_no == 1 && t[0] == "ply")) continue;
    if (t[0] == "end_header") {
      data_begin = std::min(pos, all.size());
      break;
    }
    if (t[0] == "comment" || t[0] == "obj_info") continue;
    if (t[0] == "format") {
      if (t.size() < 2) fail(file, where + ": format without a value");
      if (t[1] == "ascii") format = PlyFormat::Ascii;
      else if (t[1] == "binary_little_endian") format = PlyFormat::BinaryLE;
      else if (t[1] == "binary_big_endian") format = PlyFormat::BinaryBE;
      else fail(file, where + ": unknown format " + quote_token(t[1]));
      have_format = true;
    } else if (t[0] == "element") {
      int64_t count = 0;
      if (t.size() != 3 || !parse_int64(t[2], count) || count < 0)
        fail(file, where + ": expected 'element <name> <count>'");
      elements.push_back(Element{std::string(t[1]), uint64_t(count), {}});
    } else if (t[0] == "property") {
      if (elements.empty()) fail(file, where + ": property before any element");
      Property p;
      if (t.size() == 5 && t[1] == "list") {
        p.list = true;
        if (!type_from_name(t[2], p.count_type) || !is_integer(p.count_type))
          fail(file, where + ": bad list count type " + quote_token(t[2]));
        if (!type_from_name(t[3], p.type)) fail(file, where + ": bad list item type " + quote_token(t[3]));
        p.name = std::string(t[4]);
      } else if (t.size() == 3) {
        if (!type_from_name(t[1], p.type)) fail(file, where + ": unknown property type " + quote_token(t[1]));
        p.name = std::string(t[2]);
      } else {
        fail(file, where + ": expected 'property <type> <name>' or 'property list <count> <item> <name>'");
      }
      elements.back().props.push_back(std::move(p));
    } else {
      // Blender 2.47 wrote "Created by ..." without "comment"; a line we do
      // not understand cannot change the layout we do, so note and go on.
      sink.notes.push_back(where + ": unknown header keyword " + quote_token(t[0]) + " ignored");
    }
  }
  if (data_begin == std::string_view::npos) fail(file, "no end_header line (truncated header)");
  if (!have_format) fail(file, "header has no format line");
  const std::string_view data = all.substr(data_begin);

  // ---- the header's counts against the bytes present, before allocating:
  // every element needs at least its scalar bytes and list counts (binary),
  // or two characters per value (ascii: a digit and a separator).
  long double need = 0;
  for (const Element& e : elements) {
    size_t min_bytes = 0;
    for (const Property& p : e.props)
      min_bytes += format == PlyFormat::Ascii ? 2 : type_size(p.list ? p.count_type : p.type);
    need += static_cast<long double>(e.count) * min_bytes;
  }
  if (need > static_cast<long double>(data.size()) + 1)
    fail(file, "header promises at least " + std::to_string(static_cast<unsigned long long>(need)) +
                   " bytes of data, the file has " + std::to_string(data.size()) +
                   " (counts too large or file truncated)");

  // ---- which properties carry the geometry
  int vertex_el = -1, face_el = -1;
  int ix = -1, iy = -1, iz = -1, ilist = -1;
  for (size_t i = 0; i < elements.size(); ++i) {
    const Element& e = elements[i];
    if (e.name == "vertex" && vertex_el < 0) {
      vertex_el = int(i);
      for (size_t k = 0; k < e.props.size(); ++k) {
        const Property& p = e.props[k];
        if (p.list) continue;
        if (p.name == "x") ix = int(k);
        if (p.name == "y") iy = int(k);
        if (p.name == "z") iz = int(k);
      }
    } else if (e.name == "face" && face_el < 0) {
      face_el = int(i);
      for (size_t k = 0; k < e.props.size(); ++k)
        if (e.props[k].list && (e.props[k].name == "vertex_indices" || e.props[k].name == "vertex_index")) {
          ilist = int(k);
          break;
        }
    }
  }
  if (vertex_el < 0) fail(file, "no 'vertex' element");
  if (ix < 0 || iy < 0 || iz < 0) fail(file, "vertex element lacks scalar x, y and z properties");
  if (face_el >= 0 && ilist < 0) fail(file, "face element has no 'vertex_indices' list");
  if (elements[size_t(vertex_el)].count > 0xFFFFFFFEull) fail(file, "more than 2^32-2 vertices");
  if (face_el >= 0 && is_integer(elements[size_t(face_el)].props[size_t(ilist)].type) == false)
    fail(file, "face vertex_indices items are floating point, not integers");

  // ---- data
  Reader reader(file, format, data);
  ParsedMesh mesh;
  std::vector<uint32_t> polygon;
  ProgressThrottle progress(sink);
  const std::string short_name = std::filesystem::path(file).filename().string();
  struct Where {
    const Element* e;
    uint64_t i;
    const Property* p;
    std::string text;
  } w{nullptr, 0, nullptr, {}};
  auto where_fn = [](void* ctx) -> const std::string& {
    Where& w = *static_cast<Where*>(ctx);
    w.text = "element " + w.e->name + " " + std::to_string(w.i) + " property " + w.p->name;
    return w.text;
  };
  for (size_t ei = 0; ei < elements.size(); ++ei) {
    const Element& e = elements[ei];
    w.e = &e;
    if (e.props.empty()) continue;  // nothing stored, nothing to read
    const bool is_vertex = int(ei) == vertex_el, is_face = int(ei) == face_el;
    if (is_vertex) mesh.positions.resize(e.count * 3);
    if (is_face) mesh.indices.reserve(e.count * 3);
    for (uint64_t i = 0; i < e.count; ++i) {
      w.i = i;
      if ((i & 0xfff) == 0 && progress.due())
        progress(short_name + ": " + e.name + " " + std::to_string(i) + "/" + std::to_string(e.count));
      polygon.clear();
      for (size_t k = 0; k < e.props.size(); ++k) {
        const Property& p = e.props[k];
        w.p = &p;
        if (!p.list) {
          const double v = reader.value(p.type, where_fn, &w);
          if (is_vertex && (int(k) == ix || int(k) == iy || int(k) == iz)) {
            const float f = static_cast<float>(v);
            if (!std::isfinite(f)) fail(file, "vertex " + std::to_string(i) + ": " + p.name + " is not finite");
            mesh.positions[3 * i + (int(k) == ix ? 0 : int(k) == iy ? 1 : 2)] = f;
          }
          continue;
        }
        const double c = reader.value(p.count_type, where_fn, &w);
        if (c < 0) fail(file, where_fn(&w) + ": negative list count " + std::to_string(int64_t(c)));
        const uint64_t n = static_cast<uint64_t>(c);
        // Each item takes at least its size (binary) or 2 characters (ascii).
        if (n > reader.remaining() / (format == PlyFormat::Ascii ? 1 : type_size(p.type)) + 1)
          fail(file, where_fn(&w) + ": list of " + std::to_string(n) + " items runs past the end of the file");
        const bool indices = is_face && int(k) == ilist;
        if (indices && n < 3)
          fail(file, "face " + std::to_string(i) + ": " + std::to_string(n) + " vertices (need at least 3)");
        for (uint64_t j = 0; j < n; ++j) {
          const double v = reader.value(p.type, where_fn, &w);
          if (!indices) continue;
          if (v < 0 || v > 4294967294.0)
            fail(file, "face " + std::to_string(i) + ": vertex index " + std::to_string(int64_t(v)) + " out of range");
          polygon.push_back(static_cast<uint32_t>(v));
        }
        if (indices) {
          for (uint32_t idx : polygon)
            if (vertex_el < int(ei) && idx >= elements[size_t(vertex_el)].count)
              fail(file, "face " + std::to_string(i) + ": vertex index " + std::to_string(idx) + " out of range (" +
                             std::to_string(elements[size_t(vertex_el)].count) + " vertices)");
          fan_triangulate(polygon, mesh.indices);
        }
      }
    }
  }
  // Faces stored before the vertices (legal, rare) are checked now.
  const size_t nv = mesh.vertex_count();
  for (size_t t = 0; t < mesh.indices.size(); ++t)
    if (mesh.indices[t] >= nv)
      fail(file, "triangle " + std::to_string(t / 3) + ": vertex index " + std::to_string(mesh.indices[t]) +
                     " out of range (" + std::to_string(nv) + " vertices)");
  if (reader.remaining() > 0 && format != PlyFormat::Ascii)
    sink.notes.push_back(std::to_string(reader.remaining()) + " bytes after the last element ignored");
  if (face_el < 0) sink.notes.push_back("no face element (a point cloud)");
  if (!mesh.indices.empty()) sink.add_object(default_name, mesh);
}

}  // namespace data_tools::import_detail
