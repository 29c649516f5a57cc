#pragma once
// What the end-to-end tests share: the workspace they were built in and a shell command run
// with its output echoed (and optionally kept).
#include <cstdio>
#include <filesystem>
#include <string>

#include <sys/wait.h>

namespace hand_ik::test {

/// The workspace root, from this binary's path (<ws>/devel/lib/hand_ik/<binary>).
inline std::filesystem::path workspace() {
  return std::filesystem::canonical("/proc/self/exe").parent_path() / "../../..";
}

/// Runs `cmd` in a shell (stderr with stdout), echoes its output, stores it in `out` if
/// given; returns the exit status (-1 when it could not run or did not exit).
inline int run(const std::string& cmd, std::string* out = nullptr) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  std::string text;
  while (fgets(buf, sizeof buf, p)) text += buf;
  const int status = pclose(p);
  if (out) *out = text;
  std::fputs(text.c_str(), stdout);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace hand_ik::test
