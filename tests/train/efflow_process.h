// Running the `efflow` binary from tests as a user would: a child process with its output in a
// log file, one thread for the engine, and its exit status.
#pragma once

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace efflow::test_process {

inline const std::string kEfflow = std::string(EFFLOW_BUILD_DIR) + "/apps/efflow";

// Starts efflow with `args` (stdout and stderr to `log`, from `cwd` when given); returns its pid.
// `env`: variables set in the child after EFFLOW_NUM_THREADS=1 (which they may replace).
inline pid_t spawn(const std::vector<std::string>& args, const std::filesystem::path& log,
                   const std::filesystem::path& cwd = {},
                   const std::vector<std::pair<std::string, std::string>>& env = {}) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    if (!cwd.empty() && chdir(cwd.c_str()) != 0) _exit(126);
    setenv("EFFLOW_NUM_THREADS", "1", 1);
    for (const auto& [name, value] : env) setenv(name.c_str(), value.c_str(), 1);
    std::vector<char*> argv = {const_cast<char*>(kEfflow.c_str())};
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(kEfflow.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

// The exit code, or minus the signal that ended it.
inline int wait_for(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

inline std::string slurp(const std::filesystem::path& path) {
  std::stringstream text;
  text << std::ifstream(path).rdbuf();
  return text.str();
}

}  // namespace efflow::test_process
