// data_tools/factory.hpp — `ssdf-data generate-factory` (docs/architecture.md §6, §9).
//
// A deterministic factory hall (same seed and triangle target => byte-
// identical package): hall shell, columns, an assembly line with conveyors,
// car bodies on the line (OpenSubdiv-refined from coarse cages), robots,
// fences, shelves, pipes. At least one object is deformable (an OpenSubdiv
// cage + animation in deformable/*.json) and at least one dynamic (rigid,
// moves along the line; its motion in motion/*.json). Scales by the
// triangle target (15 M and beyond) the way a plant grows: more stations per
// line, more lines per hall, more halls — at the per-object detail of the
// default 200 k scene (targets under 60 k use a coarser detail), so the
// triangles in one view stay those of a real factory. Holds only a bounded
// number of meshes in memory at once. Every line has its dynamic car and its
// deformable hose.
#pragma once

#include <data_tools/package_writer.hpp>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

namespace data_tools {

struct FactoryOptions {
  uint64_t target_triangles = 200000;  // the package holds at least this many
  uint64_t seed = 1;
  WriterOptions writer;
};

struct FactoryReport {
  uint32_t objects = 0;
  uint64_t triangles = 0;
  uint32_t chunks = 0;
};

FactoryReport generate_factory(const std::filesystem::path& out, const FactoryOptions& options,
                               const std::function<void(const std::string&)>& progress = {});

}  // namespace data_tools
