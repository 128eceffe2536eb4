#include "process.h"

#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "vinsm/core/error.h"

namespace vinsm::testing {
namespace {

// ppid of every process, from /proc/<pid>/stat (field 4, after the parenthesised name).
std::map<pid_t, pid_t> ParentMap() {
  std::map<pid_t, pid_t> parent;
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(entry.path() / "stat");
    std::string stat;
    if (!std::getline(in, stat)) continue;
    const std::size_t close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(stat.substr(close + 1));
    char state = 0;
    pid_t ppid = 0;
    if (rest >> state >> ppid) parent[static_cast<pid_t>(std::stol(name))] = ppid;
  }
  return parent;
}

}  // namespace

std::vector<pid_t> Descendants(pid_t pid) {
  const std::map<pid_t, pid_t> parent = ParentMap();
  std::vector<pid_t> out;
  std::vector<pid_t> frontier{pid};
  while (!frontier.empty()) {
    const pid_t p = frontier.back();
    frontier.pop_back();
    for (const auto& [child, ppid] : parent) {
      if (ppid == p) {
        out.push_back(child);
        frontier.push_back(child);
      }
    }
  }
  return out;
}

ChildProcess::ChildProcess(const std::vector<std::string>& argv, const std::string& log_path) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_ = fork();
  if (pid_ < 0) throw Error("fork failed for " + argv.front());
  if (pid_ == 0) {
    setpgid(0, 0);
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    execvp(args[0], args.data());
    _exit(127);
  }
  setpgid(pid_, pid_);  // also from the parent: no window in which a signal misses the child
}

ChildProcess::~ChildProcess() { Stop(); }

bool ChildProcess::Running() {
  if (reaped_) return false;
  int status = 0;
  if (waitpid(pid_, &status, WNOHANG) == pid_) {
    reaped_ = true;
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return false;
  }
  return true;
}

bool ChildProcess::Wait(double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (Running()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

void ChildProcess::Stop(int sig, double grace_s) {
  if (pid_ <= 0) return;
  std::vector<pid_t> all = Descendants(pid_);
  if (Running()) all.push_back(pid_);
  if (all.empty()) return;
  kill(-pid_, sig);
  for (pid_t p : all) kill(p, sig);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
  const auto alive = [](pid_t p) { return kill(p, 0) == 0; };
  while (std::chrono::steady_clock::now() < end) {
    Running();  // reap our child so that kill(pid, 0) fails once it is gone
    bool any = false;
    for (pid_t p : all) any = any || (p == pid_ ? !reaped_ : alive(p));
    if (!any) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // Late children of the descendants too (a node restarting while we waited).
  for (pid_t p : Descendants(pid_)) all.push_back(p);
  kill(-pid_, SIGKILL);
  for (pid_t p : all) kill(p, SIGKILL);
  Wait(2.0);
}

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw Error("socket() failed");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof(addr);
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    close(fd);
    throw Error("cannot bind a TCP port on localhost");
  }
  const int port = ntohs(addr.sin_port);
  close(fd);
  return port;
}

std::string FindOnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (!path) return "";
  std::stringstream ss(path);
  std::string dir;
  while (std::getline(ss, dir, ':')) {
    const std::filesystem::path p = std::filesystem::path(dir) / name;
    if (access(p.c_str(), X_OK) == 0) return p.string();
  }
  return "";
}

}  // namespace vinsm::testing
