// tests/support/http_get.hpp — a blocking HTTP/1.1 GET over a loopback TCP
// socket, for the health endpoint's tests and benchmarks (ssdfd --health).
// Header-only, POSIX, no gtest.
#pragma once

#include <string>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

namespace ssdf_test {

struct HttpAnswer {
  int status = 0;      // 0: no answer (connect refused, timeout, garbage)
  std::string body;
};

// GET (or another METHOD) PATH from HOST:PORT ("127.0.0.1:8080"); reads until
// the server closes or timeout_ms passes.
inline HttpAnswer http_get(const std::string& address, const std::string& path, int timeout_ms = 3000,
                           const std::string& method = "GET") {
  HttpAnswer a;
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos) return a;
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(uint16_t(std::stoi(address.substr(colon + 1))));
  if (::inet_pton(AF_INET, address.substr(0, colon).c_str(), &sa.sin_addr) != 1) return a;
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return a;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0) {
    ::close(fd);
    return a;
  }
  const std::string req = method + " " + path + " HTTP/1.1\r\nHost: " + address + "\r\nUser-Agent: ssdf-test\r\n\r\n";
  if (::send(fd, req.data(), req.size(), MSG_NOSIGNAL) != ssize_t(req.size())) {
    ::close(fd);
    return a;
  }
  std::string got;
  char buf[4096];
  pollfd p{fd, POLLIN, 0};
  while (::poll(&p, 1, timeout_ms) == 1) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, size_t(n));
  }
  ::close(fd);
  if (got.rfind("HTTP/1.", 0) != 0 || got.size() < 12) return a;
  a.status = std::stoi(got.substr(9, 3));
  const size_t body = got.find("\r\n\r\n");
  if (body != std::string::npos) a.body = got.substr(body + 4);
  return a;
}

}  // namespace ssdf_test
