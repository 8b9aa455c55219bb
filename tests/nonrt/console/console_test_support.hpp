#pragma once
// What the console's process tests share: a child process with its output in a file, and the
// console's port read from its first line.

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "process.hpp"

namespace drivesim::test {

namespace fs = std::filesystem;

inline void sleep_ms(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

// A child process with its output in a file; SIGTERM (then SIGKILL) when destroyed.
struct Child {
  pid_t pid = 0;
  fs::path log;
  Child(const std::vector<std::string>& argv, fs::path out) : log(std::move(out)) {
    pid = fork();
    if (pid == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 1);
      dup2(fd, 2);
      std::vector<char*> a;
      for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
      a.push_back(nullptr);
      execv(a[0], a.data());
      _exit(127);
    }
  }
  int stop() {
    if (pid <= 0) return -1;
    kill(pid, SIGTERM);
    int st = 0;
    for (int i = 0; i < 300; ++i) {
      if (waitpid(pid, &st, WNOHANG) == pid) {
        pid = 0;
        return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
      }
      sleep_ms(20);
    }
    kill(pid, SIGKILL);
    waitpid(pid, &st, 0);
    pid = 0;
    return -1;
  }
  ~Child() { stop(); }
};

// The console's port from its first line ("listening on http://127.0.0.1:PORT/"), 0 if none.
inline int wait_for_port(const Child& c) {
  for (int i = 0; i < 500; ++i) {
    const std::string out = slurp(c.log);
    const auto at = out.find("listening on http://127.0.0.1:");
    if (at != std::string::npos) return std::stoi(out.substr(at + 30));
    int st = 0;
    if (waitpid(c.pid, &st, WNOHANG) == c.pid) return 0;
    sleep_ms(20);
  }
  return 0;
}

}  // namespace drivesim::test
