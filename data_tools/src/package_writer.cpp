// Package writer: chunking, Draco encoding, hierarchy, atomic commit.
#include <data_tools/package_writer.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <random>
#include <fcntl.h>
#include <unistd.h>

namespace data_tools {

namespace fs = std::filesystem;

namespace {

void write_file(const fs::path& path, std::span<const uint8_t> bytes) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw std::runtime_error(path.string() + ": cannot create");
  bool ok = bytes.empty() || std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  ok = (std::fclose(f) == 0) && ok;
  if (!ok) throw std::runtime_error(path.string() + ": write failed");
}

// The rename in commit() must never publish a file whose data is still only
// in the page cache. One syncfs() of the temporary directory's file system
// before the rename does that for every file at once; an fsync per chunk
// made generation 3-8x slower than its CPU time (measured: 200k triangles
// 2.0 s wall vs 0.25 s CPU).
void sync_directory_tree(const fs::path& dir) {
  int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) throw std::runtime_error(dir.string() + ": cannot open for sync");
  bool ok = ::syncfs(fd) == 0;
  ::close(fd);
  if (!ok) throw std::runtime_error(dir.string() + ": sync failed");
}

glm::vec3 vertex(std::span<const float> p, uint32_t i) { return {p[3 * i], p[3 * i + 1], p[3 * i + 2]}; }

}  // namespace

PackageWriter::PackageWriter(fs::path destination, WriterOptions options)
    : destination_(std::move(destination)), options_(std::move(options)) {
  if (options_.chunk_triangles < 1) throw std::invalid_argument("--chunk-triangles must be at least 1");
  if (!(options_.max_error_m > 0.0f) || !std::isfinite(options_.max_error_m))
    throw std::invalid_argument("--max-error-mm must be a positive number");
  std::error_code ec;
  if (fs::exists(destination_, ec) && !options_.overwrite)
    throw std::runtime_error(destination_.string() + ": already exists (remove it or pass --force)");
  fs::path parent = fs::absolute(destination_).parent_path();
  fs::create_directories(parent, ec);
  // A sibling, so the final rename stays on one file system.
  std::random_device rd;
  for (int attempt = 0; attempt < 16; ++attempt) {
    fs::path candidate = parent / ("." + destination_.filename().string() + ".tmp-" + std::to_string(rd()));
    if (fs::create_directory(candidate, ec)) {
      temp_dir_ = candidate;
      break;
    }
  }
  if (temp_dir_.empty()) throw std::runtime_error(parent.string() + ": cannot create a temporary directory");
  fs::create_directories(temp_dir_ / "chunks");
  manifest_.generator = options_.generator;
}

PackageWriter::~PackageWriter() {
  if (!committed_ && !temp_dir_.empty()) {
    std::error_code ec;
    fs::remove_all(temp_dir_, ec);
  }
}

uint32_t PackageWriter::add_object(const std::string& name, vgr::ObjectKind kind, const glm::mat4& transform) {
  vgr::ObjectInfo o;
  o.id = static_cast<uint32_t>(manifest_.objects.size() + 1);
  o.name = name;
  o.kind = kind;
  o.transform = transform;
  manifest_.objects.push_back(std::move(o));
  return manifest_.objects.back().id;
}

void PackageWriter::add_file(const std::string& relative_path, std::span<const uint8_t> bytes) {
  fs::path p = temp_dir_ / relative_path;
  fs::create_directories(p.parent_path());
  write_file(p, bytes);
}

void PackageWriter::set_deformable(uint32_t object_id, const std::string& relative_path) {
  if (object_id == 0 || object_id > manifest_.objects.size()) throw std::invalid_argument("no such object");
  manifest_.objects[object_id - 1].deformable = relative_path;
}

void PackageWriter::set_motion(uint32_t object_id, const std::string& relative_path) {
  if (object_id == 0 || object_id > manifest_.objects.size()) throw std::invalid_argument("no such object");
  manifest_.objects[object_id - 1].motion = relative_path;
}

namespace {
std::string clean_source_text(std::string s) {
  for (char& c : s)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = ' ';
  constexpr size_t kMax = 4096;  // vgr::parse_manifest's bound
  if (s.size() > kMax) {
    size_t cut = kMax;
    while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;  // not inside a UTF-8 sequence
    s.resize(cut);
  }
  return s;
}
}  // namespace

void PackageWriter::set_source(uint32_t object_id, vgr::ObjectSource source) {
  if (object_id == 0 || object_id > manifest_.objects.size()) throw std::invalid_argument("no such object");
  for (std::string* f : {&source.id, &source.name, &source.cls, &source.path}) *f = clean_source_text(std::move(*f));
  manifest_.objects[object_id - 1].source = std::move(source);
}

void PackageWriter::set_source_model(const std::string& format, const std::string& units, vgr::UpAxisConversion up,
                                     float tessellation_error_m) {
  if (!(tessellation_error_m >= 0.0f) || !std::isfinite(tessellation_error_m))
    throw std::invalid_argument("tessellation error must be finite and >= 0");
  manifest_.source_format = clean_source_text(format);
  manifest_.source_units = clean_source_text(units);
  manifest_.up_axis_conversion = up;
  manifest_.tessellation_error_m = tessellation_error_m;
}

std::vector<uint32_t> PackageWriter::drop_empty_objects() {
  if (committed_) throw std::logic_error("drop_empty_objects after commit");
  std::vector<uint32_t> dropped;
  std::vector<uint32_t> new_id(manifest_.objects.size() + 1, 0);
  std::vector<vgr::ObjectInfo> kept;
  kept.reserve(manifest_.objects.size());
  for (vgr::ObjectInfo& o : manifest_.objects) {
    if (o.chunks.empty()) {
      dropped.push_back(o.id);
      continue;
    }
    new_id[o.id] = static_cast<uint32_t>(kept.size() + 1);
    o.id = new_id[o.id];
    kept.push_back(std::move(o));
  }
  if (dropped.empty()) {
    manifest_.objects = std::move(kept);
    return dropped;
  }
  // Chunk files hold no object id; only the table does.
  for (vgr::ChunkInfo& c : manifest_.chunks) c.object_id = new_id[c.object_id];
  manifest_.objects = std::move(kept);
  return dropped;
}

std::vector<std::vector<uint32_t>> split_spatially(std::span<const float> positions, std::span<const uint32_t> indices,
                                                   uint32_t max_triangles) {
  const uint32_t nt = static_cast<uint32_t>(indices.size() / 3);
  std::vector<uint32_t> tris(nt);
  std::iota(tris.begin(), tris.end(), 0u);
  std::vector<glm::vec3> centroid(nt);
  for (uint32_t t = 0; t < nt; ++t)
    centroid[t] = (vertex(positions, indices[3 * t]) + vertex(positions, indices[3 * t + 1]) +
                   vertex(positions, indices[3 * t + 2])) / 3.0f;

  std::vector<std::vector<uint32_t>> out;
  // Explicit stack of [begin, end) ranges of `tris`.
  std::vector<std::pair<size_t, size_t>> stack{{0, tris.size()}};
  while (!stack.empty()) {
    auto [b, e] = stack.back();
    stack.pop_back();
    if (e - b <= max_triangles) {
      if (e > b) out.emplace_back(tris.begin() + b, tris.begin() + e);
      continue;
    }
    vgr::Aabb box;
    for (size_t i = b; i < e; ++i) box.add(centroid[tris[i]]);
    glm::vec3 ext = box.extent();
    int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
    size_t mid = b + (e - b) / 2;
    std::nth_element(tris.begin() + b, tris.begin() + mid, tris.begin() + e,
                     [&](uint32_t a, uint32_t c) {
                       if (centroid[a][axis] != centroid[c][axis]) return centroid[a][axis] < centroid[c][axis];
                       return a < c;  // deterministic on ties
                     });
    stack.push_back({mid, e});
    stack.push_back({b, mid});
  }
  return out;
}

void PackageWriter::add_mesh(uint32_t object_id, std::span<const float> positions, std::span<const uint32_t> indices) {
  if (committed_) throw std::logic_error("add_mesh after commit");
  if (object_id == 0 || object_id > manifest_.objects.size())
    throw std::invalid_argument("add_mesh: no object with id " + std::to_string(object_id));
  if (positions.size() % 3 || indices.size() % 3)
    throw std::invalid_argument("add_mesh: positions and indices must come in threes");
  const uint32_t nv = static_cast<uint32_t>(positions.size() / 3);
  for (size_t i = 0; i < positions.size(); ++i)
    if (!std::isfinite(positions[i]))
      throw std::invalid_argument("vertex " + std::to_string(i / 3) + " has a non-finite coordinate");

  // Drop degenerate triangles (see the header) before chunking.
  std::vector<uint32_t> kept;
  kept.reserve(indices.size());
  for (size_t t = 0; t < indices.size() / 3; ++t) {
    uint32_t a = indices[3 * t], b = indices[3 * t + 1], c = indices[3 * t + 2];
    for (uint32_t idx : {a, b, c})
      if (idx >= nv)
        throw std::invalid_argument("triangle " + std::to_string(t) + " index " + std::to_string(idx) +
                                    " out of range (" + std::to_string(nv) + " vertices)");
    glm::vec3 pa = vertex(positions, a), pb = vertex(positions, b), pc = vertex(positions, c);
    if (a == b || b == c || a == c || pa == pb || pb == pc || pa == pc ||
        glm::length(glm::cross(pb - pa, pc - pa)) == 0.0f) {
      ++manifest_.dropped_degenerate_triangles;
      continue;
    }
    kept.insert(kept.end(), {a, b, c});
  }

  std::vector<uint32_t> remap(nv, UINT32_MAX);
  for (const std::vector<uint32_t>& group : split_spatially(positions, kept, options_.chunk_triangles)) {
    vgr::ChunkMesh chunk;
    chunk.indices.reserve(group.size() * 3);
    std::vector<uint32_t> used;
    for (uint32_t t : group)
      for (int k = 0; k < 3; ++k) {
        uint32_t v = kept[3 * t + k];
        if (remap[v] == UINT32_MAX) {
          remap[v] = static_cast<uint32_t>(used.size());
          used.push_back(v);
          chunk.positions.insert(chunk.positions.end(), {positions[3 * v], positions[3 * v + 1], positions[3 * v + 2]});
        }
        chunk.indices.push_back(remap[v]);
      }
    for (uint32_t v : used) remap[v] = UINT32_MAX;
    write_chunk(object_id, chunk);
  }
}

void PackageWriter::write_chunk(uint32_t object_id, const vgr::ChunkMesh& mesh) {
  vgr::Aabb box;
  for (size_t v = 0; v < mesh.vertex_count(); ++v)
    box.add(glm::vec3(mesh.positions[3 * v], mesh.positions[3 * v + 1], mesh.positions[3 * v + 2]));
  const glm::vec3 ext = box.extent();
  const float extent = std::max({ext.x, ext.y, ext.z, 1e-6f});
  const int bits = vgr::position_bits_for(extent, options_.max_error_m);
  std::vector<uint8_t> bytes = vgr::encode_chunk(mesh, bits, options_.encode_speed, options_.decode_speed);

  // Decode what we wrote: the table records the stored truth (Draco may drop
  // triangles that collapse under quantisation) and catches codec surprises.
  const uint32_t index = static_cast<uint32_t>(manifest_.chunks.size());
  char name[32];
  std::snprintf(name, sizeof name, "chunks/%06u.drc", index);
  vgr::ChunkMesh decoded = vgr::decode_chunk(bytes, name);
  vgr::ChunkInfo info;
  info.index = index;
  info.file = name;
  info.object_id = object_id;
  for (size_t v = 0; v < decoded.vertex_count(); ++v)
    info.bounds.add(glm::vec3(decoded.positions[3 * v], decoded.positions[3 * v + 1], decoded.positions[3 * v + 2]));
  info.triangles = static_cast<uint32_t>(decoded.triangle_count());
  info.vertices = static_cast<uint32_t>(decoded.vertex_count());
  info.bytes = bytes.size();
  info.position_bits = bits;
  info.max_error_m = vgr::quantisation_error_bound(extent, bits);
  manifest_.dropped_degenerate_triangles += mesh.triangle_count() - decoded.triangle_count();
  if (info.triangles == 0) return;  // everything collapsed: store nothing

  write_file(temp_dir_ / name, bytes);
  vgr::ObjectInfo& obj = manifest_.objects[object_id - 1];
  obj.chunks.push_back(index);
  obj.triangles += info.triangles;
  obj.bounds.add(info.bounds.transformed(obj.transform));
  manifest_.triangles += info.triangles;
  manifest_.max_error_m = std::max(manifest_.max_error_m, info.max_error_m);
  manifest_.chunks.push_back(std::move(info));
  if (on_progress) on_progress(manifest_.triangles, static_cast<uint32_t>(manifest_.chunks.size()));
}

void build_hierarchy(vgr::Manifest& m, uint32_t leaf_size) {
  m.hierarchy.clear();
  m.leaf_chunks.resize(m.chunks.size());
  std::iota(m.leaf_chunks.begin(), m.leaf_chunks.end(), 0u);
  if (m.chunks.empty()) return;
  std::vector<vgr::Aabb> world(m.chunks.size());
  for (const vgr::ChunkInfo& c : m.chunks) world[c.index] = c.bounds.transformed(m.objects[c.object_id - 1].transform);

  // Recursive build; children get larger indices than parents (the reader
  // checks this to rule out cycles).
  struct Task { size_t node, b, e; };
  m.hierarchy.push_back({});
  std::vector<Task> stack{{0, 0, m.chunks.size()}};
  while (!stack.empty()) {
    Task t = stack.back();
    stack.pop_back();
    vgr::Aabb box, centres;
    for (size_t i = t.b; i < t.e; ++i) {
      box.add(world[m.leaf_chunks[i]]);
      centres.add(world[m.leaf_chunks[i]].center());
    }
    m.hierarchy[t.node].bounds = box;
    if (t.e - t.b <= leaf_size) {
      m.hierarchy[t.node].first = static_cast<uint32_t>(t.b);
      m.hierarchy[t.node].count = static_cast<uint32_t>(t.e - t.b);
      continue;
    }
    glm::vec3 ext = centres.extent();
    int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : (ext.y >= ext.z ? 1 : 2);
    size_t mid = t.b + (t.e - t.b) / 2;
    std::nth_element(m.leaf_chunks.begin() + t.b, m.leaf_chunks.begin() + mid, m.leaf_chunks.begin() + t.e,
                     [&](uint32_t a, uint32_t c) {
                       float ca = world[a].center()[axis], cc = world[c].center()[axis];
                       return ca != cc ? ca < cc : a < c;
                     });
    size_t left = m.hierarchy.size();
    m.hierarchy.push_back({});
    m.hierarchy.push_back({});
    m.hierarchy[t.node].left = static_cast<int32_t>(left);
    m.hierarchy[t.node].right = static_cast<int32_t>(left + 1);
    stack.push_back({left + 1, mid, t.e});
    stack.push_back({left, t.b, mid});
  }
}

const vgr::Manifest& PackageWriter::commit() {
  if (committed_) return manifest_;
  if (manifest_.chunks.empty()) throw std::runtime_error("nothing to write: the input has no (non-degenerate) triangles");
  manifest_.bounds = vgr::Aabb{};
  for (const vgr::ObjectInfo& o : manifest_.objects) manifest_.bounds.add(o.bounds);
  for (vgr::ObjectInfo& o : manifest_.objects)
    if (o.bounds.empty()) o.bounds = vgr::Aabb{glm::vec3(o.transform[3]), glm::vec3(o.transform[3])};
  build_hierarchy(manifest_);
  std::string text = vgr::serialize_manifest(manifest_);
  // Validate with the reader before publishing: a package the writer commits
  // is always one the reader accepts.
  (void)vgr::parse_manifest(text, (temp_dir_ / vgr::kManifestName).string());
  write_file(temp_dir_ / vgr::kManifestName,
                    std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
  sync_directory_tree(temp_dir_);
  std::error_code ec;
  if (fs::exists(destination_, ec)) {
    if (!options_.overwrite) throw std::runtime_error(destination_.string() + ": appeared while writing");
    fs::remove_all(destination_, ec);
    if (ec) throw std::runtime_error(destination_.string() + ": cannot replace: " + ec.message());
  }
  fs::rename(temp_dir_, destination_, ec);
  if (ec) throw std::runtime_error(destination_.string() + ": rename failed: " + ec.message());
  committed_ = true;
  // Make the rename itself durable (best effort: the package is complete either way).
  int dir_fd = ::open(fs::absolute(destination_).parent_path().c_str(), O_RDONLY | O_DIRECTORY);
  if (dir_fd >= 0) {
    (void)::fsync(dir_fd);
    ::close(dir_fd);
  }
  return manifest_;
}

}  // namespace data_tools
