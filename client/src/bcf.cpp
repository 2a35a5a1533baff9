// BCF-XML 2.1 / 3.0 writing: markup, viewpoint, version, zipped with libzip
// (client/bcf.hpp).
#include <client/bcf.hpp>

#include <zip.h>

#include <cstdio>
#include <deque>
#include <memory>
#include <sstream>

namespace client {

namespace {

std::string xml_escape(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&apos;"; break;
      default:
        // XML 1.0 forbids most control characters even escaped.
        if (static_cast<unsigned char>(c) >= 0x20 || c == '\t' || c == '\n' || c == '\r') o += c;
    }
  }
  return o;
}

// Package frame (+Y up) -> BCF / IFC frame (+Z up).
protocol::Vec3 to_bcf(const protocol::Vec3& v) { return {v[0], -v[2], v[1]}; }

std::string xyz(const char* tag, const protocol::Vec3& package_frame) {
  const protocol::Vec3 v = to_bcf(package_frame);
  char buf[256];
  std::snprintf(buf, sizeof buf, "<%s><X>%.9g</X><Y>%.9g</Y><Z>%.9g</Z></%s>", tag, double(v[0]), double(v[1]),
                double(v[2]), tag);
  return buf;
}

constexpr const char* kXmlHead = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";

std::string version_xml(BcfVersion v) {
  std::ostringstream x;
  x << kXmlHead;
  if (v == BcfVersion::V2_1)
    x << "<Version VersionId=\"2.1\"><DetailedVersion>2.1</DetailedVersion></Version>\n";
  else
    x << "<Version VersionId=\"3.0\"/>\n";
  return x.str();
}

std::string markup_xml(const BcfTopic& t, BcfVersion v, const std::string& date, const std::string& author) {
  std::ostringstream x;
  const bool snapshot = !t.snapshot_png.empty();
  x << kXmlHead << "<Markup>\n";
  x << "  <Topic Guid=\"" << t.guid << "\" TopicType=\"" << xml_escape(t.topic_type) << "\" TopicStatus=\""
    << xml_escape(t.status) << "\">\n";
  x << "    <Title>" << xml_escape(t.title) << "</Title>\n";
  if (v == BcfVersion::V2_1) {
    for (const std::string& l : t.labels) x << "    <Labels>" << xml_escape(l) << "</Labels>\n";
  } else if (!t.labels.empty()) {
    x << "    <Labels>";
    for (const std::string& l : t.labels) x << "<Label>" << xml_escape(l) << "</Label>";
    x << "</Labels>\n";
  }
  x << "    <CreationDate>" << date << "</CreationDate>\n";
  x << "    <CreationAuthor>" << xml_escape(author) << "</CreationAuthor>\n";
  x << "    <Description>" << xml_escape(t.description) << "</Description>\n";
  auto viewpoint = [&](const char* element) {
    x << "<" << element << " Guid=\"" << t.viewpoint_guid << "\"><Viewpoint>viewpoint.bcfv</Viewpoint>";
    if (snapshot) x << "<Snapshot>snapshot.png</Snapshot>";
    x << "</" << element << ">";
  };
  if (v == BcfVersion::V3_0) {
    x << "    <Viewpoints>";
    viewpoint("ViewPoint");
    x << "</Viewpoints>\n";
  }
  x << "  </Topic>\n";
  if (v == BcfVersion::V2_1) {
    x << "  ";
    viewpoint("Viewpoints");
    x << "\n";
  }
  x << "</Markup>\n";
  return x.str();
}

std::string viewpoint_xml(const BcfTopic& t, BcfVersion v) {
  std::ostringstream x;
  x << kXmlHead << "<VisualizationInfo Guid=\"" << t.viewpoint_guid << "\">\n  <Components>\n";
  if (!t.components.empty()) {
    x << "    <Selection>\n";
    for (const BcfComponent& c : t.components) {
      x << "      <Component";
      if (!c.ifc_guid.empty()) x << " IfcGuid=\"" << xml_escape(c.ifc_guid) << "\"";
      x << "><OriginatingSystem>ssdf</OriginatingSystem><AuthoringToolId>" << xml_escape(c.authoring_tool_id)
        << "</AuthoringToolId></Component>\n";
    }
    x << "    </Selection>\n";
  }
  x << "    <Visibility DefaultVisibility=\"true\"/>\n  </Components>\n";
  const BcfCamera& c = t.camera;
  x << "  <PerspectiveCamera>\n    " << xyz("CameraViewPoint", c.position) << "\n    "
    << xyz("CameraDirection", c.direction) << "\n    " << xyz("CameraUpVector", c.up) << "\n    <FieldOfView>"
    << c.fov_y_deg << "</FieldOfView>\n";
  if (v == BcfVersion::V3_0) x << "    <AspectRatio>" << c.aspect << "</AspectRatio>\n";
  x << "  </PerspectiveCamera>\n";
  if (!t.lines.empty()) {
    x << "  <Lines>\n";
    for (const auto& [a, b] : t.lines)
      x << "    <Line>" << xyz("StartPoint", a) << xyz("EndPoint", b) << "</Line>\n";
    x << "  </Lines>\n";
  }
  x << "</VisualizationInfo>\n";
  return x.str();
}

struct ZipDiscard {
  void operator()(zip_t* z) const { zip_discard(z); }
};

}  // namespace

std::string guid_from(const std::string& key) {
  // Two 64-bit FNV-1a hashes, mixed (splitmix64): stable across runs and
  // platforms, and with the version-4 / variant bits of RFC 4122.
  auto fnv = [&](uint64_t basis) {
    uint64_t h = basis;
    for (unsigned char c : key) h = (h ^ c) * 1099511628211ull;
    h ^= h >> 30, h *= 0xbf58476d1ce4e5b9ull, h ^= h >> 27, h *= 0x94d049bb133111ebull, h ^= h >> 31;
    return h;
  };
  uint64_t hi = fnv(14695981039346656037ull), lo = fnv(0x9e3779b97f4a7c15ull);
  hi = (hi & ~0xf000ull) | 0x4000ull;                   // version 4
  lo = (lo & 0x3fffffffffffffffull) | 0x8000000000000000ull;  // variant 10
  char buf[40];
  std::snprintf(buf, sizeof buf, "%08x-%04x-%04x-%04x-%012llx", unsigned(hi >> 32), unsigned((hi >> 16) & 0xffff),
                unsigned(hi & 0xffff), unsigned(lo >> 48), (unsigned long long)(lo & 0xffffffffffffull));
  return buf;
}

void write_bcf(const std::filesystem::path& file, const std::vector<BcfTopic>& topics, BcfVersion version,
               const std::string& creation_date, const std::string& author) {
  const std::filesystem::path tmp = file.string() + ".part";
  std::error_code ec;
  std::filesystem::remove(tmp, ec);
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path(), ec);
  int err = 0;
  std::unique_ptr<zip_t, ZipDiscard> z(zip_open(tmp.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err));
  if (!z) {
    zip_error_t ze;
    zip_error_init_with_code(&ze, err);
    const std::string why = zip_error_strerror(&ze);
    zip_error_fini(&ze);
    throw Error(Error::Kind::Io, "--bcf " + file.string() + ": " + why);
  }
  std::deque<std::string> texts;  // libzip reads the buffers at zip_close
  auto add = [&](const std::string& name, const void* data, size_t size) {
    zip_source_t* s = zip_source_buffer(z.get(), data, size, 0);
    if (!s || zip_file_add(z.get(), name.c_str(), s, ZIP_FL_OVERWRITE | ZIP_FL_ENC_UTF_8) < 0) {
      if (s) zip_source_free(s);
      throw Error(Error::Kind::Io, "--bcf " + file.string() + ": " + name + ": " + zip_strerror(z.get()));
    }
  };
  auto add_text = [&](const std::string& name, std::string text) {
    texts.push_back(std::move(text));
    add(name, texts.back().data(), texts.back().size());
  };
  add_text("bcf.version", version_xml(version));
  for (const BcfTopic& t : topics) {
    add_text(t.guid + "/markup.bcf", markup_xml(t, version, creation_date, author));
    add_text(t.guid + "/viewpoint.bcfv", viewpoint_xml(t, version));
    if (!t.snapshot_png.empty()) add(t.guid + "/snapshot.png", t.snapshot_png.data(), t.snapshot_png.size());
  }
  if (zip_close(z.get()) < 0)
    throw Error(Error::Kind::Io, "--bcf " + file.string() + ": " + zip_strerror(z.get()));
  z.release();  // closed: nothing to discard
  std::filesystem::rename(tmp, file, ec);
  if (ec) throw Error(Error::Kind::Io, "--bcf " + file.string() + ": " + ec.message());
}

}  // namespace client
