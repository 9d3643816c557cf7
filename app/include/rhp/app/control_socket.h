#pragma once
// The daemon's command interface: a Unix stream socket carrying one JSON object per line each
// way (request, then reply). Requests are {"command": "<name>", ...}; replies are
// {"ok": true, ...} or {"ok": false, "error": "<what is wrong>"}.
//
// Server side (ControlServer): non-blocking, served from the daemon's main thread by poll().
// A client may send several requests on one connection. Bounded: at most kMaxClients
// connections (more are refused with an error reply), lines of at most kMaxLineBytes (a longer
// one is answered with an error and the connection closed), and malformed JSON is answered
// with an error naming the byte offset of the parse failure; nothing a client sends can crash
// the daemon or make it wait.
//
// Client side (control_request): connect, send one request, wait for its reply line.

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace rhp::app {

class ControlSocketError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ControlServer {
 public:
  using Handler = std::function<nlohmann::json(const nlohmann::json& request)>;
  static constexpr std::size_t kMaxClients = 16;
  static constexpr std::size_t kMaxLineBytes = 64 * 1024;

  /// Binds and listens on `path`. A stale socket file (nobody listening) is replaced; a live one
  /// (another daemon answers) is refused with ControlSocketError, as is any socket error.
  explicit ControlServer(std::string path);
  ~ControlServer();  ///< closes every connection and unlinks the socket file
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  /// File descriptors to poll for reading (the listener and every client).
  [[nodiscard]] std::vector<int> poll_fds() const;
  /// Accepts pending connections and serves every complete request line with `handler` (which
  /// may throw: the exception text becomes the error reply). Never blocks.
  void serve(const Handler& handler);
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::size_t clients() const { return clients_.size(); }

 private:
  struct Client {
    int fd = -1;
    std::string in;
    std::string out;
  };
  void accept_pending();
  /// False when the client is to be closed.
  bool serve_client(Client& client, const Handler& handler);

  std::string path_;
  int listen_fd_ = -1;
  std::vector<Client> clients_;
};

/// The reply of one request to the daemon at `path`. Throws ControlSocketError when nobody
/// listens there, on timeout, or when the reply is not a JSON object.
[[nodiscard]] nlohmann::json control_request(const std::string& path, const nlohmann::json& request,
                                             int timeout_ms = 5000);

}  // namespace rhp::app
