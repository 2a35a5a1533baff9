// OpenVDB distance grid, query side (see ssdf/reference/distance_grid.hpp). The only
// translation unit of ssdf that includes OpenVDB (~20 s to compile, docs/architecture.md §8).
#include <ssdf/reference/distance_grid.hpp>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <system_error>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace ssdf {

struct DistanceGrid::Impl {
  openvdb::FloatGrid::ConstPtr grid;
  DistanceGridInfo info;
};

DistanceGrid::DistanceGrid() = default;
DistanceGrid::~DistanceGrid() = default;
DistanceGrid::DistanceGrid(DistanceGrid&&) noexcept = default;
DistanceGrid& DistanceGrid::operator=(DistanceGrid&&) noexcept = default;

namespace {

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& why) {
  throw DistanceGridError(file.string() + ": " + why);
}

std::vector<uint32_t> parse_ids(const std::filesystem::path& file, const std::string& text) {
  std::vector<uint32_t> ids;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    char* end = nullptr;
    unsigned long v = std::strtoul(item.c_str(), &end, 10);
    if (!end || *end != '\0' || v == 0 || v > 0xffffffffu)
      fail(file, std::string("metadata ") + kGridMetaExcluded + ": bad object id '" + item + "'");
    ids.push_back(uint32_t(v));
  }
  return ids;
}

}  // namespace

DistanceGrid DistanceGrid::open(const std::filesystem::path& path) {
  openvdb::initialize();  // idempotent, thread-safe (registers grid types)
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) fail(path, "no such file");
  if (!std::filesystem::is_regular_file(path, ec)) fail(path, "not a regular file");

  openvdb::GridBase::Ptr base;
  try {
    openvdb::io::File file(path.string());
    file.open(/*delayLoad=*/false);
    if (!file.hasGrid(kDistanceGridName)) {
      std::string names;
      for (auto it = file.beginName(); it != file.endName(); ++it) names += (names.empty() ? "" : ", ") + *it;
      file.close();
      fail(path, std::string("no grid named '") + kDistanceGridName + "' (grids: " +
                     (names.empty() ? "none" : names) + ")");
    }
    base = file.readGrid(kDistanceGridName);
    file.close();
  } catch (const DistanceGridError&) {
    throw;
  } catch (const openvdb::Exception& e) {
    fail(path, std::string("not a readable OpenVDB file: ") + e.what());
  } catch (const std::exception& e) {
    fail(path, std::string("not a readable OpenVDB file: ") + e.what());
  }

  openvdb::FloatGrid::Ptr grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
  if (!grid) fail(path, std::string("grid '") + kDistanceGridName + "' has type " + base->type() + ", expected float");
  const openvdb::math::Transform& xf = grid->transform();
  if (!xf.isLinear()) fail(path, "grid transform is not linear");
  const openvdb::Vec3d vs = xf.voxelSize();
  if (!(vs[0] > 0.0) || std::abs(vs[0] - vs[1]) > 1e-9 * vs[0] || std::abs(vs[0] - vs[2]) > 1e-9 * vs[0])
    fail(path, "voxels are not cubic");

  auto impl = std::make_unique<Impl>();
  DistanceGridInfo& info = impl->info;
  info.file = path;
  info.voxel_m = float(vs[0]);
  // The band: our metadata if present, else the grid background (OpenVDB's
  // meshToUnsignedDistanceField sets it to the band width in world units).
  info.band_m = grid->background();
  if (auto m = grid->getMetadata<openvdb::FloatMetadata>(kGridMetaBand)) info.band_m = m->value();
  if (!(info.band_m > 0.0f) || !std::isfinite(info.band_m))
    fail(path, std::string("metadata ") + kGridMetaBand + " must be a positive finite number");
  if (auto m = grid->getMetadata<openvdb::StringMetadata>(kGridMetaExcluded))
    info.excluded_objects = parse_ids(path, m->value());
  if (auto m = grid->getMetadata<openvdb::Int32Metadata>(kGridMetaFormat))
    if (m->value() != kDistanceGridFormat)
      fail(path, "grid format " + std::to_string(m->value()) + " is not supported (expected " +
                     std::to_string(kDistanceGridFormat) + ")");
  info.active_voxels = grid->activeVoxelCount();
  info.memory_bytes = grid->memUsage();
  if (info.active_voxels == 0) fail(path, "grid has no active voxels");
  const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
  const openvdb::Vec3d lo = xf.indexToWorld(box.min().asVec3d()), hi = xf.indexToWorld(box.max().asVec3d());
  info.bounds_min = glm::vec3(float(lo[0]), float(lo[1]), float(lo[2]));
  info.bounds_max = glm::vec3(float(hi[0]), float(hi[1]), float(hi[2]));
  impl->grid = grid;

  DistanceGrid out;
  out.impl_ = std::move(impl);
  return out;
}

const DistanceGridInfo& DistanceGrid::info() const {
  if (!impl_) throw DistanceGridError("DistanceGrid: not opened");
  return impl_->info;
}

namespace {

using Sampler = openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler>;

float sample_one(const Sampler& sampler, float band, const glm::vec3& p) {
  if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return std::numeric_limits<float>::infinity();
  const float v = sampler.wsSample(openvdb::Vec3d(p.x, p.y, p.z));
  return v < band ? v : std::numeric_limits<float>::infinity();
}

}  // namespace

float DistanceGrid::sample(const glm::vec3& world) const {
  if (!impl_) throw DistanceGridError("DistanceGrid: not opened");
  openvdb::FloatGrid::ConstAccessor acc = impl_->grid->getConstAccessor();
  Sampler sampler(acc, impl_->grid->transform());
  return sample_one(sampler, impl_->info.band_m, world);
}

std::vector<float> DistanceGrid::sample(std::span<const glm::vec3> world, int threads) const {
  if (!impl_) throw DistanceGridError("DistanceGrid: not opened");
  std::vector<float> out(world.size());
  // One accessor per task: ValueAccessor caches tree nodes and is not
  // thread-safe; the grid itself is read-only here.
  auto sample_range = [&](const tbb::blocked_range<size_t>& r) {
    openvdb::FloatGrid::ConstAccessor acc = impl_->grid->getConstAccessor();
    Sampler sampler(acc, impl_->grid->transform());
    for (size_t i = r.begin(); i != r.end(); ++i) out[i] = sample_one(sampler, impl_->info.band_m, world[i]);
  };
  const tbb::blocked_range<size_t> all(0, world.size(), 4096);
  if (threads == 1)
    sample_range(tbb::blocked_range<size_t>(0, world.size()));
  else if (threads > 1)
    tbb::task_arena(threads).execute([&] { tbb::parallel_for(all, sample_range); });
  else
    tbb::parallel_for(all, sample_range);
  return out;
}

}  // namespace ssdf
