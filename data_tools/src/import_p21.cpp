// The ISO 10303-21 header check shared by the STEP and IFC importers
// (import_internal.hpp): what schema a file claims and whether it is whole,
// before a library spends minutes on it. Both OCCT and IfcOpenShell accept a
// truncated file and import whatever entities they got, silently dropping
// the rest; the terminator check turns that into an error naming the file.
#include "import_internal.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>

namespace data_tools::import_detail {

namespace fs = std::filesystem;

namespace {

// The first quoted string after `keyword(` (possibly nested parentheses):
// FILE_SCHEMA(('IFC4')) -> IFC4. Empty if there is none.
std::string first_string_after(const std::string& text, const std::string& keyword) {
  size_t k = text.find(keyword);
  if (k == std::string::npos) return {};
  size_t q = text.find('\'', k + keyword.size());
  size_t stop = text.find(';', k + keyword.size());
  if (q == std::string::npos || (stop != std::string::npos && stop < q)) return {};
  size_t e = text.find('\'', q + 1);
  if (e == std::string::npos) return {};
  return text.substr(q + 1, std::min<size_t>(e - q - 1, 200));
}

}  // namespace

P21Header read_p21_header(const std::string& file, const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) fail(file, "is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(file, "cannot open");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size <= 0) fail(file, "empty file");
  in.seekg(0);
  std::string head(size_t(std::min<std::streamoff>(size, 64 * 1024)), '\0');
  in.read(head.data(), std::streamsize(head.size()));

  size_t start = 0;
  if (head.compare(0, 3, "\xEF\xBB\xBF") == 0) start = 3;  // UTF-8 byte order mark
  while (start < head.size() && std::isspace(static_cast<unsigned char>(head[start]))) ++start;
  if (head.compare(start, 13, "ISO-10303-21;") != 0)
    fail(file, "not an ISO 10303-21 (STEP physical) file: it does not start with 'ISO-10303-21;'");
  const size_t endsec = head.find("ENDSEC;");
  const std::string header = head.substr(0, endsec);

  // The keywords are upper case in every exporter seen; the standard allows
  // only upper case for them (ISO 10303-21 §5.4).
  P21Header h;
  h.schema = first_string_after(header, "FILE_SCHEMA");
  if (h.schema.empty()) fail(file, "header has no FILE_SCHEMA (('...')) entry");
  std::transform(h.schema.begin(), h.schema.end(), h.schema.begin(),
                 [](unsigned char c) { return char(std::toupper(c)); });
  // "AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }": keep the name only.
  if (size_t sp = h.schema.find_first_of(" {"); sp != std::string::npos) h.schema.resize(sp);
  h.description = first_string_after(header, "FILE_DESCRIPTION");

  // The end: the last non-space bytes must be the terminator.
  const std::streamoff tail_len = std::min<std::streamoff>(size, 512);
  std::string tail(size_t(tail_len), '\0');
  in.seekg(size - tail_len);
  in.read(tail.data(), std::streamsize(tail.size()));
  while (!tail.empty() && std::isspace(static_cast<unsigned char>(tail.back()))) tail.pop_back();
  static const std::string kEnd = "END-ISO-10303-21;";
  if (tail.size() < kEnd.size() || tail.compare(tail.size() - kEnd.size(), kEnd.size(), kEnd) != 0)
    fail(file, "truncated: the file does not end with 'END-ISO-10303-21;' (" + std::to_string(size) + " bytes)");
  return h;
}

}  // namespace data_tools::import_detail
