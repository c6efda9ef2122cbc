// Headless Chromium driven through the DevTools protocol over a pipe (--remote-debugging-pipe:
// Chromium reads NUL-terminated JSON commands on fd 3 and writes replies and events on fd 4), for
// browser tests that need more than --dump-dom: evaluate script in the page, wait for a state,
// collect console errors and exceptions, screenshots, downloads. Debian's `chromium`; WebGL
// through SwiftShader (--use-angle=swiftshader --enable-unsafe-swiftshader). Header-only, test
// support; every wait has a deadline and throws std::runtime_error on timeout.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace idm::testing {

inline bool HaveChromiumBinary() {
  return std::system("command -v chromium > /dev/null 2>&1") == 0;
}

inline std::string DecodeBase64(const std::string& in) {
  auto val = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::string out;
  int bits = 0, acc = 0;
  for (char c : in) {
    const int v = val(c);
    if (v < 0) continue;
    acc = (acc << 6) | v;
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>((acc >> bits) & 0xFF);
    }
  }
  return out;
}

class ChromiumCdp {
 public:
  /// Starts chromium with a fresh profile in `profile_dir` and a window of width x height.
  ChromiumCdp(const std::string& profile_dir, int width = 1280, int height = 900)
      : width_(width), height_(height) {
    int to_child[2], from_child[2];
    if (::pipe(to_child) != 0 || ::pipe(from_child) != 0) throw std::runtime_error("pipe");
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork");
    if (pid_ == 0) {
      const int r = ::fcntl(to_child[0], F_DUPFD, 10), w = ::fcntl(from_child[1], F_DUPFD, 10);
      ::dup2(r, 3);
      ::dup2(w, 4);
      for (int fd : {to_child[0], to_child[1], from_child[0], from_child[1], r, w}) {
        if (fd > 4) ::close(fd);
      }
      const int devnull = ::open("/dev/null", O_WRONLY);
      ::dup2(devnull, 1);
      ::dup2(devnull, 2);
      const std::string profile = "--user-data-dir=" + profile_dir;
      const std::string size =
          "--window-size=" + std::to_string(width) + "," + std::to_string(height);
      ::setpgid(0, 0);
      ::execlp("chromium", "chromium", "--headless", "--no-sandbox", "--remote-debugging-pipe",
               profile.c_str(), size.c_str(), "--use-angle=swiftshader",
               "--enable-unsafe-swiftshader", "--autoplay-policy=no-user-gesture-required",
               "--no-first-run", "--hide-scrollbars", "about:blank", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::close(to_child[0]);
    ::close(from_child[1]);
    to_ = to_child[1];
    from_ = from_child[0];
    ::signal(SIGPIPE, SIG_IGN);
  }
  ~ChromiumCdp() {
    if (to_ >= 0) ::close(to_);
    if (from_ >= 0) ::close(from_);
    if (pid_ > 0) {
      ::kill(-pid_, SIGKILL);
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  ChromiumCdp(const ChromiumCdp&) = delete;
  ChromiumCdp& operator=(const ChromiumCdp&) = delete;

  /// A command; `browser`: to the browser target, else to the attached page. Returns "result".
  nlohmann::json Call(const std::string& method,
                      const nlohmann::json& params = nlohmann::json::object(), bool browser = false,
                      double timeout_s = 30) {
    const int id = ++next_id_;
    nlohmann::json msg = {{"id", id}, {"method", method}, {"params", params}};
    if (!browser && !session_.empty()) msg["sessionId"] = session_;
    const std::string text = msg.dump() + std::string(1, '\0');
    if (::write(to_, text.data(), text.size()) != static_cast<ssize_t>(text.size())) {
      throw std::runtime_error("chromium: cannot write " + method);
    }
    const Clock::time_point deadline = Clock::now() + ToDuration(timeout_s);
    for (;;) {
      const nlohmann::json m = Next(deadline, method);
      if (m.contains("id") && m["id"] == id) {
        if (m.contains("error")) throw std::runtime_error(method + ": " + m["error"].dump());
        return m.value("result", nlohmann::json::object());
      }
    }
  }

  /// Opens `url` in a new page (console, log and page events on), waits for its load event.
  void Open(const std::string& url) {
    const std::string target =
        Call("Target.createTarget", {{"url", "about:blank"}}, true)["targetId"];
    session_ =
        Call("Target.attachToTarget", {{"targetId", target}, {"flatten", true}}, true)["sessionId"];
    Call("Runtime.enable");
    Call("Log.enable");
    Call("Page.enable");
    Call("Emulation.setDeviceMetricsOverride",
         {{"width", width_}, {"height", height_}, {"deviceScaleFactor", 1}, {"mobile", false}});
    loaded_ = false;
    Call("Page.navigate", {{"url", url}});
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (!loaded_) Next(deadline, "Page.loadEventFired");
  }

  /// Evaluates `expr` (a promise is awaited) and returns its value; throws on an exception.
  nlohmann::json Eval(const std::string& expr, double timeout_s = 30) {
    const nlohmann::json r = Call(
        "Runtime.evaluate", {{"expression", expr}, {"awaitPromise", true}, {"returnByValue", true}},
        false, timeout_s);
    if (r.contains("exceptionDetails")) {
      throw std::runtime_error("script error in '" + expr + "': " + r["exceptionDetails"].dump());
    }
    return r["result"].value("value", nlohmann::json());
  }

  /// Polls `expr` until it is true (every 50 ms); false on timeout.
  bool WaitFor(const std::string& expr, double timeout_s = 20) {
    const Clock::time_point deadline = Clock::now() + ToDuration(timeout_s);
    while (Clock::now() < deadline) {
      if (Eval("!!(" + expr + ")") == true) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }

  /// Console errors, uncaught exceptions and error log entries (CSP violations among them)
  /// seen so far, as text.
  const std::vector<std::string>& Errors() const { return errors_; }

  /// PNG of the viewport written to `path`.
  void Screenshot(const std::string& path) {
    const nlohmann::json r = Call("Page.captureScreenshot", {{"format", "png"}});
    std::ofstream(path, std::ios::binary) << DecodeBase64(r["data"].get<std::string>());
  }

  /// Downloads go to `dir` (Browser.setDownloadBehavior).
  void AllowDownloads(const std::string& dir) {
    Call("Browser.setDownloadBehavior", {{"behavior", "allow"}, {"downloadPath", dir}}, true);
  }

 private:
  using Clock = std::chrono::steady_clock;
  static Clock::duration ToDuration(double s) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
  }

  nlohmann::json Next(Clock::time_point deadline, const std::string& waiting_for) {
    for (;;) {
      const size_t end = buf_.find('\0');
      if (end != std::string::npos) {
        nlohmann::json m = nlohmann::json::parse(buf_.substr(0, end));
        buf_.erase(0, end + 1);
        Observe(m);
        return m;
      }
      const int ms = static_cast<int>(
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count());
      if (ms <= 0) throw std::runtime_error("chromium: timed out waiting for " + waiting_for);
      pollfd p{from_, POLLIN, 0};
      if (::poll(&p, 1, ms) <= 0) continue;
      char chunk[65536];
      const ssize_t n = ::read(from_, chunk, sizeof(chunk));
      if (n <= 0) throw std::runtime_error("chromium exited while waiting for " + waiting_for);
      buf_.append(chunk, static_cast<size_t>(n));
    }
  }

  void Observe(const nlohmann::json& m) {
    if (!m.contains("method")) return;
    const std::string method = m["method"];
    const nlohmann::json& p = m.value("params", nlohmann::json::object());
    if (method == "Page.loadEventFired") loaded_ = true;
    if (method == "Runtime.exceptionThrown") errors_.push_back("exception: " + p.dump());
    if (method == "Runtime.consoleAPICalled" && p.value("type", "") == "error") {
      errors_.push_back("console.error: " + p.dump());
    }
    if (method == "Log.entryAdded" && p.contains("entry") &&
        p["entry"].value("level", "") == "error") {
      errors_.push_back("log: " + p["entry"].dump());
    }
  }

  int width_, height_;
  pid_t pid_ = -1;
  int to_ = -1, from_ = -1;
  int next_id_ = 0;
  std::string buf_, session_;
  bool loaded_ = false;
  std::vector<std::string> errors_;
};

}  // namespace idm::testing
