#pragma once
// Test support for the tests that run whole processes: a shell command bounded by timeout(1)
// with its output captured, and a file read whole. No timing is asserted with these: the bound
// only keeps a hung process from hanging the suite.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace drivesim::test {

struct Result {
  int status = -1;  // exit status (-1: did not exit normally)
  std::string out;  // stdout and stderr together
};

// Runs `cmd` in /bin/sh, bounded by timeout(1) at timeout_s, capturing stdout and stderr.
inline Result sh(const std::string& cmd, int timeout_s = 120) {
  Result r;
  FILE* p = popen(("timeout " + std::to_string(timeout_s) + " " + cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

// The whole file ("" when it cannot be read).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

}  // namespace drivesim::test
