// `ssdf-data bake-vdb` (see data_tools/vdb_bake.hpp). The only translation
// unit of data_tools that includes OpenVDB (~20 s to compile, docs/architecture.md §8).
#include <data_tools/vdb_bake.hpp>

#include <ssdf/reference/distance_grid_format.hpp>
#include <vgr/format/package.hpp>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/MeshToVolume.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <system_error>

namespace data_tools {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

uint64_t peak_rss_bytes() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return uint64_t(ru.ru_maxrss) * 1024u;  // Linux reports kilobytes
}

// OpenVDB's interrupter concept (openvdb/util/NullInterrupter.h): start/end
// bracket the conversion; wasInterrupted(percent) is polled — from TBB worker
// threads with percent = -1 inside the voxeliser, from the calling thread
// with rough percentages between phases. Only the latter are reported.
struct ProgressInterrupter {
  const std::function<void(const std::string&)>* progress = nullptr;
  std::atomic<int> last{-1};
  void start(const char* name = nullptr) {
    if (*progress) (*progress)(std::string("meshToUnsignedDistanceField: ") + (name ? name : "start"));
  }
  void end() {
    if (*progress) (*progress)("meshToUnsignedDistanceField: done");
  }
  bool wasInterrupted(int percent = -1) {
    if (percent >= 0 && percent != last.exchange(percent) && *progress)
      (*progress)("voxelising: " + std::to_string(percent) + "%");
    return false;
  }
};

// Writes bytes to `dir/.name.tmp-PID` and renames it onto `dir/name`:
// readers see the old or the new file, never half of one.
void write_atomic(const std::filesystem::path& dir, const std::string& name, const std::string& text) {
  const std::filesystem::path tmp = dir / ("." + name + ".tmp-" + std::to_string(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(tmp.string() + ": cannot create");
    out.write(text.data(), std::streamsize(text.size()));
    out.flush();
    if (!out) {
      out.close();
      std::filesystem::remove(tmp);
      throw std::runtime_error(tmp.string() + ": write failed");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, dir / name, ec);
  if (ec) {
    std::filesystem::remove(tmp);
    throw std::runtime_error((dir / name).string() + ": rename failed: " + ec.message());
  }
}

std::string join_ids(const std::vector<uint32_t>& ids) {
  std::string s;
  for (uint32_t id : ids) s += (s.empty() ? "" : ",") + std::to_string(id);
  return s;
}

}  // namespace

VdbBakeReport bake_vdb(const std::filesystem::path& package_dir, const VdbBakeOptions& options,
                       const std::function<void(const std::string&)>& progress) {
  const auto t_start = Clock::now();
  auto say = [&](const std::string& m) { if (progress) progress(m); };

  if (!(options.voxel_m > 0.0f) || !std::isfinite(options.voxel_m))
    throw std::invalid_argument("bake-vdb: voxel size must be a positive number of metres");
  if (!(options.band_m > 0.0f) || !std::isfinite(options.band_m))
    throw std::invalid_argument("bake-vdb: band must be a positive number of metres");
  const float band_voxels = options.band_m / options.voxel_m + 2.0f;  // +2: trilinear support, see header
  if (band_voxels > 2000.0f)
    throw std::invalid_argument("bake-vdb: band " + std::to_string(options.band_m) + " m is " +
                                std::to_string(int(band_voxels)) + " voxels wide (max 2000): raise the voxel size");
  if (options.file_name.empty() || options.file_name.find('/') != std::string::npos ||
      options.file_name.front() == '.')
    throw std::invalid_argument("bake-vdb: file name '" + options.file_name + "' must be a plain file name");

  vgr::Package pkg = vgr::Package::open(package_dir);
  const vgr::Manifest& m = pkg.manifest();
  for (uint32_t id : options.exclude)
    if (!m.find_object(id))
      throw std::invalid_argument("bake-vdb: --exclude " + std::to_string(id) + ": no such object in " +
                                  (package_dir / vgr::kManifestName).string());

  VdbBakeReport report;
  std::vector<const vgr::ObjectInfo*> objects;
  uint32_t chunks_total = 0;
  for (const vgr::ObjectInfo& o : m.objects) {
    if (std::find(options.exclude.begin(), options.exclude.end(), o.id) != options.exclude.end()) {
      ++report.objects_excluded;
    } else if (o.kind != vgr::ObjectKind::Static) {
      ++report.objects_skipped;
    } else {
      objects.push_back(&o);
      chunks_total += uint32_t(o.chunks.size());
    }
  }

  // Decode + transform to world (the renderer's geometry, Draco-quantised).
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  double area = 0.0;
  uint32_t chunks_done = 0;
  for (const vgr::ObjectInfo* o : objects) {
    bool any = false;
    for (uint32_t ci : o->chunks) {
      vgr::ChunkMesh mesh = pkg.load_chunk(ci);
      const uint32_t base = uint32_t(points.size());
      if (points.size() + mesh.vertex_count() > 0xffffffffull)
        throw std::invalid_argument("bake-vdb: more than 2^32 vertices: bake fewer objects");
      for (size_t v = 0; v < mesh.vertex_count(); ++v) {
        glm::vec4 w = o->transform * glm::vec4(mesh.positions[3 * v], mesh.positions[3 * v + 1],
                                               mesh.positions[3 * v + 2], 1.0f);
        points.emplace_back(w.x, w.y, w.z);
      }
      for (size_t t = 0; t < mesh.triangle_count(); ++t) {
        const uint32_t a = mesh.indices[3 * t], b = mesh.indices[3 * t + 1], c = mesh.indices[3 * t + 2];
        triangles.emplace_back(base + a, base + b, base + c);
        const openvdb::Vec3s& pa = points[base + a];
        area += 0.5 * double((points[base + b] - pa).cross(points[base + c] - pa).length());
      }
      any = any || mesh.triangle_count() > 0;
      ++chunks_done;
      if (chunks_done % 16 == 0 || chunks_done == chunks_total)
        say("decoded " + std::to_string(chunks_done) + "/" + std::to_string(chunks_total) + " chunks, " +
            std::to_string(triangles.size()) + " triangles");
    }
    if (any) ++report.objects_baked;
  }
  report.triangles = triangles.size();
  report.decode_s = since(t_start);
  if (triangles.empty())
    throw std::invalid_argument("bake-vdb: " + package_dir.string() +
                                ": no static triangles left to bake (all excluded or non-static)");

  // Voxels of a thin shell: area x (2 x band) / voxel^3 (an upper estimate:
  // overlapping bands of nearby surfaces share voxels).
  const double vox = double(options.voxel_m), band_world = double(band_voxels) * vox;
  const double est = area * 2.0 * band_world / (vox * vox * vox);
  report.estimated_voxels = est > 1.8e19 ? UINT64_MAX : uint64_t(est);
  if (options.max_voxels && est > double(options.max_voxels))
    throw std::invalid_argument("bake-vdb: ~" + std::to_string(report.estimated_voxels) + " voxels estimated (" +
                                std::to_string(area) + " m^2 of surface, band " + std::to_string(options.band_m) +
                                " m, voxel " + std::to_string(options.voxel_m * 1000.0f) +
                                " mm) exceeds the limit of " + std::to_string(options.max_voxels) +
                                ": raise --voxel-mm or lower --band-m");
  say("voxelising " + std::to_string(triangles.size()) + " triangles, voxel " +
      std::to_string(options.voxel_m * 1000.0f) + " mm, band " + std::to_string(options.band_m) + " m (" +
      std::to_string(band_voxels) + " voxels), ~" + std::to_string(report.estimated_voxels) + " voxels");

  openvdb::initialize();
  const auto t_conv = Clock::now();
  openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(vox);
  ProgressInterrupter interrupter;
  interrupter.progress = &progress;
  openvdb::FloatGrid::Ptr grid = openvdb::tools::meshToUnsignedDistanceField<openvdb::FloatGrid>(
      interrupter, *xform, points, triangles, std::vector<openvdb::Vec4I>(), band_voxels);
  report.convert_s = since(t_conv);
  { std::vector<openvdb::Vec3s>().swap(points); std::vector<openvdb::Vec3I>().swap(triangles); }
  report.active_voxels = grid->activeVoxelCount();
  report.grid_bytes = grid->memUsage();

  grid->setName(ssdf::kDistanceGridName);
  grid->setGridClass(openvdb::GRID_UNKNOWN);  // unsigned: not a level set
  grid->insertMeta(ssdf::kGridMetaBand, openvdb::FloatMetadata(options.band_m));
  grid->insertMeta(ssdf::kGridMetaVoxel, openvdb::FloatMetadata(options.voxel_m));
  std::vector<uint32_t> excluded = options.exclude;
  std::sort(excluded.begin(), excluded.end());
  excluded.erase(std::unique(excluded.begin(), excluded.end()), excluded.end());
  grid->insertMeta(ssdf::kGridMetaExcluded, openvdb::StringMetadata(join_ids(excluded)));
  grid->insertMeta(ssdf::kGridMetaFormat, openvdb::Int32Metadata(ssdf::kDistanceGridFormat));
  grid->insertMeta(ssdf::kGridMetaTriangles, openvdb::Int64Metadata(int64_t(report.triangles)));

  // Write grid (temp + rename), then the manifest naming it.
  const auto t_write = Clock::now();
  const std::filesystem::path final_path = package_dir / options.file_name;
  const std::filesystem::path tmp =
      package_dir / ("." + options.file_name + ".tmp-" + std::to_string(::getpid()));
  say("writing " + final_path.string());
  try {
    openvdb::io::File file(tmp.string());
    file.write(openvdb::GridCPtrVec{grid});
    file.close();
  } catch (const openvdb::Exception& e) {
    std::filesystem::remove(tmp);
    throw std::runtime_error(tmp.string() + ": OpenVDB write failed: " + e.what());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, final_path, ec);
  if (ec) {
    std::filesystem::remove(tmp);
    throw std::runtime_error(final_path.string() + ": rename failed: " + ec.message());
  }
  report.file_bytes = std::filesystem::file_size(final_path);

  vgr::Manifest updated = m;
  updated.distance_grid = options.file_name;
  write_atomic(package_dir, vgr::kManifestName, vgr::serialize_manifest(updated));
  report.write_s = since(t_write);
  report.file = final_path;
  report.total_s = since(t_start);
  report.peak_rss_bytes = peak_rss_bytes();
  return report;
}

}  // namespace data_tools
