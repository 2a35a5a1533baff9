// ssdf-shader-interface OUT — writes the shader interface table
// (ssdf/shader_interface.hpp) as GLSL #defines to OUT, at build time
// (ssdf/CMakeLists.txt), so the shaders see the very numbers the C++ binds.
// Leaves OUT untouched when its content is already the same (no rebuild of
// what embeds or validates it).
#include <ssdf/shader_interface.hpp>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <iterator>

int main(int argc, char** argv) {
  if (argc == 2 && (std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0)) {
    std::cout << "Usage: ssdf-shader-interface OUT\n"
                 "Writes ssdf/shader_interface.hpp's table as GLSL #defines to OUT (a build step).\n";
    return 0;
  }
  if (argc != 2) {
    std::cerr << "ssdf-shader-interface: expected one argument, the output file (see --help)\n";
    return 2;
  }
  const std::string text = ssdf::shader_interface_glsl();
  {
    std::ifstream in(argv[1], std::ios::binary);
    const std::string old((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in && old == text) return 0;
  }
  const std::string tmp = std::string(argv[1]) + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out.flush()) {
      std::cerr << "ssdf-shader-interface: cannot write " << tmp << "\n";
      return 1;
    }
  }
  if (std::rename(tmp.c_str(), argv[1]) != 0) {
    std::cerr << "ssdf-shader-interface: cannot rename " << tmp << " to " << argv[1] << "\n";
    return 1;
  }
  return 0;
}
