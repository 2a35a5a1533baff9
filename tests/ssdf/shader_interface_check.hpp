// Checks a linked GL program's interface against the shader interface table
// (ssdf/shader_interface.hpp), as the driver reports it: ssdf's programs in
// tests/ssdf/test_shader_interface.cpp, vgr's in
// tests/vgr/test_vgr_shader_interface.cpp. For each program:
//  * every active storage block is a row by its GLSL name (Name, or NameK
//    for a buffer split over count blocks) and is bound at the row's value
//    (+ K); no two active blocks share a binding;
//  * std430: the stride of the block's unsized array, or the whole block's
//    size where it has none, is the C++ twin's sizeof, and the members sit
//    at the twin's field offsets;
//  * every sampler / image uniform is a row by name, set to the row's unit;
//    no two samplers (or two images) share a unit.
// Test code, header-only.
#pragma once

#include <ssdf/gl.hpp>
#include <ssdf/shader_interface.hpp>

#include <gtest/gtest.h>

#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace ssdf_test {

// A row and the block index within it (NameK -> K).
struct SymbolMatch {
  const ssdf::ShaderSymbol* symbol = nullptr;
  uint32_t index = 0;
};

inline SymbolMatch find_symbol(ssdf::ShaderSymbolKind kind, std::string_view name) {
  for (const ssdf::ShaderSymbol& s : ssdf::kShaderInterface) {
    if (s.kind != kind) continue;
    std::string_view names = s.glsl_names;
    while (!names.empty()) {
      const size_t end = names.find(' ');
      const std::string_view word = names.substr(0, end);
      names = end == std::string_view::npos ? std::string_view() : names.substr(end + 1);
      if (s.count == 1) {
        if (name == word) return {&s, 0};
        continue;
      }
      if (name.size() <= word.size() || name.substr(0, word.size()) != word) continue;
      const std::string_view digits = name.substr(word.size());
      if (digits.find_first_not_of("0123456789") != std::string_view::npos) continue;
      const uint32_t k = uint32_t(std::stoul(std::string(digits)));
      if (k < s.count) return {&s, k};
    }
  }
  return {};
}

inline std::string resource_name(GLuint program, GLenum interface, GLuint index) {
  GLint max_len = 0;
  glGetProgramInterfaceiv(program, interface, GL_MAX_NAME_LENGTH, &max_len);
  std::string name(size_t(std::max(max_len, 1)), '\0');
  GLsizei len = 0;
  glGetProgramResourceName(program, interface, index, GLsizei(name.size()), &len, name.data());
  name.resize(size_t(len));
  return name;
}

inline bool is_plain_uniform_type(GLenum type) {
  switch (type) {
    case GL_FLOAT: case GL_FLOAT_VEC2: case GL_FLOAT_VEC3: case GL_FLOAT_VEC4:
    case GL_INT: case GL_INT_VEC2: case GL_INT_VEC3: case GL_INT_VEC4:
    case GL_UNSIGNED_INT: case GL_UNSIGNED_INT_VEC2: case GL_UNSIGNED_INT_VEC3: case GL_UNSIGNED_INT_VEC4:
    case GL_BOOL: case GL_BOOL_VEC2: case GL_BOOL_VEC3: case GL_BOOL_VEC4:
    case GL_FLOAT_MAT2: case GL_FLOAT_MAT3: case GL_FLOAT_MAT4:
    case GL_FLOAT_MAT2x3: case GL_FLOAT_MAT2x4: case GL_FLOAT_MAT3x2:
    case GL_FLOAT_MAT3x4: case GL_FLOAT_MAT4x2: case GL_FLOAT_MAT4x3:
    case GL_DOUBLE: case GL_DOUBLE_VEC2: case GL_DOUBLE_VEC3: case GL_DOUBLE_VEC4:
      return true;
    default:
      return false;
  }
}

inline bool is_image_type(GLenum type) {
  switch (type) {
    case GL_IMAGE_1D: case GL_IMAGE_2D: case GL_IMAGE_3D: case GL_IMAGE_2D_RECT: case GL_IMAGE_CUBE:
    case GL_IMAGE_BUFFER: case GL_IMAGE_1D_ARRAY: case GL_IMAGE_2D_ARRAY: case GL_IMAGE_CUBE_MAP_ARRAY:
    case GL_IMAGE_2D_MULTISAMPLE: case GL_IMAGE_2D_MULTISAMPLE_ARRAY:
    case GL_INT_IMAGE_1D: case GL_INT_IMAGE_2D: case GL_INT_IMAGE_3D: case GL_INT_IMAGE_2D_RECT:
    case GL_INT_IMAGE_CUBE: case GL_INT_IMAGE_BUFFER: case GL_INT_IMAGE_1D_ARRAY: case GL_INT_IMAGE_2D_ARRAY:
    case GL_INT_IMAGE_CUBE_MAP_ARRAY: case GL_INT_IMAGE_2D_MULTISAMPLE: case GL_INT_IMAGE_2D_MULTISAMPLE_ARRAY:
    case GL_UNSIGNED_INT_IMAGE_1D: case GL_UNSIGNED_INT_IMAGE_2D: case GL_UNSIGNED_INT_IMAGE_3D:
    case GL_UNSIGNED_INT_IMAGE_2D_RECT: case GL_UNSIGNED_INT_IMAGE_CUBE: case GL_UNSIGNED_INT_IMAGE_BUFFER:
    case GL_UNSIGNED_INT_IMAGE_1D_ARRAY: case GL_UNSIGNED_INT_IMAGE_2D_ARRAY:
    case GL_UNSIGNED_INT_IMAGE_CUBE_MAP_ARRAY: case GL_UNSIGNED_INT_IMAGE_2D_MULTISAMPLE:
    case GL_UNSIGNED_INT_IMAGE_2D_MULTISAMPLE_ARRAY:
      return true;
    default:
      return false;
  }
}

// `seen` collects "MACRO" / "MACRO+K" of every row (and split block) the
// program uses, for the check that the table has no stale rows.
// triangle_nodes: the program was built with ABUF_TRIANGLES (16-byte nodes).
inline void check_program_interface(const ssdf::gl::Program& program, bool triangle_nodes,
                                    std::set<std::string>* seen = nullptr) {
  SCOPED_TRACE("program " + program.name());
  const GLuint id = program.id();
  ASSERT_NE(id, 0u);
  auto note = [&](const SymbolMatch& m) {
    if (seen) seen->insert(std::string(m.symbol->macro) + "+" + std::to_string(m.index));
  };

  GLint blocks = 0;
  glGetProgramInterfaceiv(id, GL_SHADER_STORAGE_BLOCK, GL_ACTIVE_RESOURCES, &blocks);
  std::set<GLint> bindings;
  for (GLint b = 0; b < blocks; ++b) {
    const std::string name = resource_name(id, GL_SHADER_STORAGE_BLOCK, GLuint(b));
    SCOPED_TRACE("storage block " + name);
    const GLenum props[] = {GL_BUFFER_BINDING, GL_BUFFER_DATA_SIZE, GL_NUM_ACTIVE_VARIABLES};
    GLint v[3] = {};
    glGetProgramResourceiv(id, GL_SHADER_STORAGE_BLOCK, GLuint(b), 3, props, 3, nullptr, v);
    const GLint binding = v[0], data_size = v[1], n_vars = v[2];
    EXPECT_TRUE(bindings.insert(binding).second) << "binding " << binding << " is bound by two active blocks";
    const SymbolMatch m = find_symbol(ssdf::ShaderSymbolKind::StorageBlock, name);
    if (!m.symbol) {
      ADD_FAILURE() << "block " << name << " is in no row of ssdf/shader_interface.hpp";
      continue;
    }
    note(m);
    EXPECT_EQ(binding, GLint(m.symbol->value + m.index)) << "row " << m.symbol->macro;
    const ssdf::ShaderStruct* twin =
        triangle_nodes && m.symbol->twin_triangles ? m.symbol->twin_triangles : m.symbol->twin;
    const GLint bytes = GLint(twin ? twin->size : m.symbol->bytes);

    std::vector<GLint> vars(size_t(std::max(n_vars, 0)));
    const GLenum vars_prop = GL_ACTIVE_VARIABLES;
    if (n_vars > 0)
      glGetProgramResourceiv(id, GL_SHADER_STORAGE_BLOCK, GLuint(b), 1, &vars_prop, n_vars, nullptr, vars.data());
    bool unsized = false;
    for (GLint var : vars) {
      const std::string vname = resource_name(id, GL_BUFFER_VARIABLE, GLuint(var));
      const GLenum vprops[] = {GL_OFFSET, GL_TOP_LEVEL_ARRAY_SIZE, GL_TOP_LEVEL_ARRAY_STRIDE, GL_ARRAY_SIZE,
                               GL_ARRAY_STRIDE};
      GLint vv[5] = {};
      glGetProgramResourceiv(id, GL_BUFFER_VARIABLE, GLuint(var), 5, vprops, 5, nullptr, vv);
      // The block's unsized array (size 0): of structs, its element stride is
      // the top-level one ("a[0].field"); of scalars or vectors, the variable's.
      const GLint stride = vv[1] == 0 ? vv[2] : vv[3] == 0 ? vv[4] : -1;
      if (stride >= 0) {
        unsized = true;
        EXPECT_EQ(stride, bytes) << vname << ": array stride vs sizeof of the C++ element (row " << m.symbol->macro
                                 << ")";
      }
      // Members of a struct element ("a[0].field") or of the block itself
      // ("field") sit at the twin's offsets; plain arrays have no fields.
      const size_t dot = vname.rfind('.');
      const bool member = dot != std::string::npos || vname.find('[') == std::string::npos;
      if (!twin || !member) continue;
      const std::string field = dot == std::string::npos ? vname : vname.substr(dot + 1);
      const ssdf::ShaderField* f = nullptr;
      for (const ssdf::ShaderField& tf : twin->fields)
        if (tf.name == field) f = &tf;
      if (!f) {
        ADD_FAILURE() << vname << ": no field " << field << " in the C++ twin " << twin->name;
        continue;
      }
      EXPECT_EQ(vv[0], GLint(f->offset)) << vname << ": offset vs " << twin->name << "::" << field;
    }
    if (!unsized) {
      // A block without an array is the twin itself: every field at its
      // offset (above) and none more; the driver may pad the size to a vec4
      // (Mesa reports 16 for PassCounters' 8 bytes).
      EXPECT_TRUE(data_size >= bytes && data_size < bytes + 16)
          << "block size " << data_size << " vs sizeof of the C++ twin " << bytes << " (row " << m.symbol->macro << ")";
      if (twin) {
        EXPECT_EQ(size_t(n_vars), twin->fields.size()) << "members vs the fields of " << twin->name;
      }
    }
  }

  GLint uniforms = 0;
  glGetProgramInterfaceiv(id, GL_UNIFORM, GL_ACTIVE_RESOURCES, &uniforms);
  std::set<GLint> image_units, texture_units;
  for (GLint u = 0; u < uniforms; ++u) {
    const GLenum props[] = {GL_TYPE, GL_BLOCK_INDEX, GL_LOCATION};
    GLint v[3] = {};
    glGetProgramResourceiv(id, GL_UNIFORM, GLuint(u), 3, props, 3, nullptr, v);
    if (v[1] != -1 || is_plain_uniform_type(GLenum(v[0]))) continue;
    const std::string name = resource_name(id, GL_UNIFORM, GLuint(u));
    SCOPED_TRACE("uniform " + name);
    const bool image = is_image_type(GLenum(v[0]));
    const SymbolMatch m =
        find_symbol(image ? ssdf::ShaderSymbolKind::Image : ssdf::ShaderSymbolKind::TextureUnit, name);
    if (!m.symbol) {
      ADD_FAILURE() << (image ? "image " : "sampler ") << name << " is in no row of ssdf/shader_interface.hpp";
      continue;
    }
    note(m);
    GLint unit = -1;
    glGetUniformiv(id, v[2], &unit);
    EXPECT_EQ(unit, GLint(m.symbol->value)) << "row " << m.symbol->macro;
    EXPECT_TRUE((image ? image_units : texture_units).insert(unit).second) << "unit " << unit << " used twice";
  }
  EXPECT_EQ(glGetError(), GLenum(GL_NO_ERROR));
}

}  // namespace ssdf_test
