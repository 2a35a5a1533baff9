// shader_interface_glsl.cpp — the shader interface table
// (ssdf/shader_interface.hpp) as GLSL. Pure C++: compiled into ssdf and
// into the build-time generator (ssdf/tools/write_shader_interface_glsl.cpp),
// which runs before ssdf's shaders are embedded or validated.
#include <ssdf/shader_interface.hpp>

#include <cstdio>

namespace ssdf {

namespace {

const char* section_title(ShaderSymbolKind kind) {
  switch (kind) {
    case ShaderSymbolKind::StorageBlock: return "SSBO binding points";
    case ShaderSymbolKind::Image: return "image units";
    case ShaderSymbolKind::TextureUnit: return "texture units";
    case ShaderSymbolKind::StatusWord: return "A-buffer status word indices (abuf_status[])";
    case ShaderSymbolKind::Constant: return "constants";
  }
  return "?";
}

// Bindings, units and indices as plain ints (GLSL layout qualifiers and
// array indices); constants as uint literals, large ones in hex.
std::string value_text(const ShaderSymbol& s) {
  char buf[32];
  if (s.kind != ShaderSymbolKind::Constant)
    std::snprintf(buf, sizeof buf, "%u", unsigned(s.value));
  else if (s.value < 256)
    std::snprintf(buf, sizeof buf, "%uu", unsigned(s.value));
  else
    std::snprintf(buf, sizeof buf, "0x%xu", unsigned(s.value));
  return buf;
}

// "Fragments OutFragments" with count 4 -> "Fragments0..3 OutFragments0..3".
std::string names_text(const ShaderSymbol& s) {
  std::string out;
  std::string_view names = s.glsl_names;
  while (!names.empty()) {
    size_t end = names.find(' ');
    std::string_view word = names.substr(0, end);
    if (!out.empty()) out += ' ';
    out += word;
    if (s.count > 1) out += "0.." + std::to_string(s.count - 1);
    names = end == std::string_view::npos ? std::string_view() : names.substr(end + 1);
  }
  return out;
}

}  // namespace

std::string shader_interface_glsl() {
  std::string s =
      "// shader_interface.glsl: generated at build time from ssdf/include/ssdf/shader_interface.hpp\n"
      "// (kShaderInterface); do not edit. Every program gets it right after its #version line\n"
      "// (docs/architecture.md section 3).\n";
  const ShaderSymbolKind order[] = {ShaderSymbolKind::StorageBlock, ShaderSymbolKind::Image,
                                    ShaderSymbolKind::TextureUnit, ShaderSymbolKind::StatusWord,
                                    ShaderSymbolKind::Constant};
  for (ShaderSymbolKind kind : order) {
    s += "\n// ";
    s += section_title(kind);
    s += "\n";
    for (const ShaderSymbol& sym : kShaderInterface) {
      if (sym.kind != kind) continue;
      s += "#define ";
      s += sym.macro;
      s += ' ';
      s += value_text(sym);
      s += "  // ";
      if (!sym.glsl_names.empty()) s += names_text(sym) + ": ";
      s += sym.meaning;
      s += '\n';
    }
  }
  s += "\n// std430 structs (C++ twins of the same name)\n";
  for (const ShaderStruct* st : kShaderStructs) {
    if (!st->declare_in_glsl) continue;
    s += "struct ";
    s += st->name;
    s += " {\n";
    for (const ShaderField& f : st->fields) {
      s += "  ";
      s += f.glsl_type;
      s += ' ';
      s += f.name;
      s += ";\n";
    }
    s += "};\n";
  }
  return s;
}

}  // namespace ssdf
