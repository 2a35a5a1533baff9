// Private to the client library: RFC 4180 quoting for the CSV reports.
#pragma once

#include <string>

namespace client::detail {

inline std::string csv_quote(const std::string& v) {
  std::string o = "\"";
  for (char c : v) o += c == '"' ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

}  // namespace client::detail
