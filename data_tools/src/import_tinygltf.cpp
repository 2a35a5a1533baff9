// tinygltf's implementation, alone in this translation unit because it takes
// ~20 s to compile (docs/architecture.md §8); the import_gltf*.cpp files use its declarations.
//
// Built without TINYGLTF_ENABLE_DRACO on purpose: tinygltf 2.7's Draco path
// (ParseDracoExtension) indexes bufferViews/accessors from the file without
// range checks, dereferences a null attribute for an unknown Draco unique id
// and silently truncates decoded indices to the accessor's component size —
// all reachable from a hostile file. import_gltf_draco.cpp decodes
// KHR_draco_mesh_compression itself with libdraco after checking every
// reference. Images are never decoded (geometry only), so no stb_image either:
// TINYGLTF_NO_STB_IMAGE*, TINYGLTF_NO_EXTERNAL_IMAGE and a no-op image loader.
#define TINYGLTF_IMPLEMENTATION
// The three below must match import_gltf_internal.hpp (they change inline code).
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>
