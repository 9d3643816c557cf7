#include "rhp/app/control_socket.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <utility>

namespace rhp::app {

namespace {

std::string errno_text(const std::string& what) {
  return what + ": " + std::strerror(errno);
}

sockaddr_un address_of(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof(addr.sun_path)) {
    throw ControlSocketError("control socket path '" + path + "' must have 1.." +
                             std::to_string(sizeof(addr.sun_path) - 1) + " characters");
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  return addr;
}

/// A connected stream socket to `path`, or -1 with errno set.
int connect_to(const std::string& path) {
  const sockaddr_un addr = address_of(path);
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  if (connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    const int err = errno;
    close(fd);
    errno = err;
    return -1;
  }
  return fd;
}

nlohmann::json error_reply(const std::string& what) {
  return {{"ok", false}, {"error", what}};
}

}  // namespace

ControlServer::ControlServer(std::string path) : path_(std::move(path)) {
  const sockaddr_un addr = address_of(path_);
  // A socket file with a live listener belongs to another daemon; one without is stale.
  const int probe = connect_to(path_);
  if (probe >= 0) {
    close(probe);
    throw ControlSocketError("control socket " + path_ + " is in use: another rhpd answers there");
  }
  if (unlink(path_.c_str()) != 0 && errno != ENOENT) {
    throw ControlSocketError(errno_text("cannot remove the stale control socket " + path_));
  }
  listen_fd_ = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) throw ControlSocketError(errno_text("socket"));
  if (bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
      listen(listen_fd_, 8) != 0) {
    const std::string what = errno_text("cannot listen on the control socket " + path_);
    close(listen_fd_);
    throw ControlSocketError(what);
  }
}

ControlServer::~ControlServer() {
  for (Client& c : clients_) close(c.fd);
  if (listen_fd_ >= 0) {
    close(listen_fd_);
    unlink(path_.c_str());
  }
}

std::vector<int> ControlServer::poll_fds() const {
  std::vector<int> fds{listen_fd_};
  for (const Client& c : clients_) fds.push_back(c.fd);
  return fds;
}

void ControlServer::accept_pending() {
  for (;;) {
    const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;  // EAGAIN: none pending (other errors: try again on the next poll)
    if (clients_.size() >= kMaxClients) {
      const std::string reply =
          error_reply("too many connections (" + std::to_string(kMaxClients) + ")").dump() + "\n";
      (void)!write(fd, reply.data(), reply.size());
      close(fd);
      continue;
    }
    clients_.push_back(Client{fd, {}, {}});
  }
}

bool ControlServer::serve_client(Client& client, const Handler& handler) {
  char buffer[4096];
  bool open = true;
  for (;;) {
    const ssize_t n = read(client.fd, buffer, sizeof(buffer));
    if (n > 0) {
      client.in.append(buffer, static_cast<std::size_t>(n));
      if (client.in.size() > kMaxLineBytes + sizeof(buffer)) break;
      continue;
    }
    if (n == 0) open = false;  // peer closed its side
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) open = false;
    break;
  }
  std::size_t newline;
  while ((newline = client.in.find('\n')) != std::string::npos) {
    const std::string line = client.in.substr(0, newline);
    client.in.erase(0, newline + 1);
    nlohmann::json reply;
    if (line.size() > kMaxLineBytes) {
      reply = error_reply("request longer than " + std::to_string(kMaxLineBytes) + " bytes");
      open = false;
    } else {
      try {
        const nlohmann::json request = nlohmann::json::parse(line);
        if (!request.is_object() || !request.contains("command") ||
            !request["command"].is_string()) {
          reply = error_reply("a request is a JSON object with a string \"command\"");
        } else {
          reply = handler(request);
        }
      } catch (const nlohmann::json::parse_error& e) {
        reply = error_reply("malformed JSON at byte " + std::to_string(e.byte) + ": " + e.what());
      } catch (const std::exception& e) {
        reply = error_reply(e.what());
      }
    }
    client.out += reply.dump() + "\n";
  }
  if (client.in.size() > kMaxLineBytes) {
    client.out +=
        error_reply("request longer than " + std::to_string(kMaxLineBytes) + " bytes").dump() +
        "\n";
    client.in.clear();
    open = false;
  }
  // Replies are small; a client that does not read them loses its connection instead of
  // making the daemon wait.
  while (!client.out.empty()) {
    const ssize_t n = send(client.fd, client.out.data(), client.out.size(), MSG_NOSIGNAL);
    if (n <= 0) {
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK) && client.out.size() < kMaxLineBytes) {
        break;  // the rest goes on the next serve()
      }
      return false;
    }
    client.out.erase(0, static_cast<std::size_t>(n));
  }
  return open || !client.out.empty();
}

void ControlServer::serve(const Handler& handler) {
  accept_pending();
  for (std::size_t i = 0; i < clients_.size();) {
    if (serve_client(clients_[i], handler)) {
      ++i;
    } else {
      close(clients_[i].fd);
      clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
    }
  }
}

nlohmann::json control_request(const std::string& path, const nlohmann::json& request,
                               int timeout_ms) {
  const int fd = connect_to(path);
  if (fd < 0) {
    throw ControlSocketError(errno_text("no rhpd answers at " + path));
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  auto remaining_ms = [&] {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    return static_cast<int>(std::max<long long>(0, left.count()));
  };
  const std::string line = request.dump() + "\n";
  std::string reply;
  try {
    std::size_t sent = 0;
    while (sent < line.size()) {
      const ssize_t n = send(fd, line.data() + sent, line.size() - sent, MSG_NOSIGNAL);
      if (n < 0) throw ControlSocketError(errno_text("sending to rhpd at " + path));
      sent += static_cast<std::size_t>(n);
    }
    char buffer[4096];
    while (reply.find('\n') == std::string::npos) {
      pollfd p{fd, POLLIN, 0};
      const int ready = poll(&p, 1, remaining_ms());
      if (ready == 0) {
        throw ControlSocketError("rhpd at " + path + " did not reply within " +
                                 std::to_string(timeout_ms) + " ms");
      }
      if (ready < 0 && errno == EINTR) continue;
      const ssize_t n = read(fd, buffer, sizeof(buffer));
      if (n <= 0) throw ControlSocketError("rhpd at " + path + " closed the connection");
      reply.append(buffer, static_cast<std::size_t>(n));
      if (reply.size() > ControlServer::kMaxLineBytes * 16) {
        throw ControlSocketError("reply from rhpd at " + path + " is too long");
      }
    }
  } catch (...) {
    close(fd);
    throw;
  }
  close(fd);
  reply.resize(reply.find('\n'));
  nlohmann::json parsed;
  try {
    parsed = nlohmann::json::parse(reply);
  } catch (const nlohmann::json::parse_error& e) {
    throw ControlSocketError("reply from rhpd at " + path + " is not JSON (byte " +
                             std::to_string(e.byte) + ")");
  }
  if (!parsed.is_object()) {
    throw ControlSocketError("reply from rhpd at " + path + " is not a JSON object");
  }
  return parsed;
}

}  // namespace rhp::app
