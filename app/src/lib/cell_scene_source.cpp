#include "rhp/app/cell_scene_source.h"

#include <nlohmann/json.hpp>

#include "rhp/app/control_socket.h"
#include "rhp/app/virtual_cell.h"
#include "rhp/sim/scene_json.h"

namespace rhp::app {

namespace {

class LocalCellSource final : public CellSceneSource {
 public:
  LocalCellSource(const std::string& cell_path, std::uint64_t task_seed,
                  CellWorld::JointReader joints)
      : world_(cell_world_options(cell_path, task_seed), std::move(joints)) {
    world_.start();
  }
  ~LocalCellSource() override { world_.stop(); }

  sim::Task prepare(int index, const RegionOverride& region) override {
    return world_.prepare(index, region.x, region.y, region.radius);
  }
  void lay_out() override {
    try {
      world_.lay_out();
    } catch (const std::exception& e) {
      throw CellSceneSourceError(e.what());
    }
  }
  void clear() override { world_.clear(); }
  bool latest(scene::SceneState& out) override { return world_.observe(out); }
  bool truth(scene::SceneState& out, bool& at_rest) override { return world_.truth(out, &at_rest); }
  [[nodiscard]] std::string describe() const override {
    return "simulated cell (in-process world following the measured joints)";
  }

 private:
  CellWorld world_;
};

class RemoteCellSource final : public CellSceneSource {
 public:
  RemoteCellSource(std::string socket_path, int timeout_ms)
      : path_(std::move(socket_path)), timeout_ms_(timeout_ms) {
    (void)call({{"command", "status"}});  // fails here if nobody serves the socket
  }

  sim::Task prepare(int index, const RegionOverride& region) override {
    nlohmann::json request = {{"command", "prepare"}, {"index", index}};
    if (region.x && region.y) {
      request["region"] = {{"x", *region.x}, {"y", *region.y}};
      if (region.radius) request["region"]["radius"] = *region.radius;
    }
    const nlohmann::json reply = call(request);
    try {
      return reply.at("task").get<sim::Task>();
    } catch (const std::exception& e) {
      throw CellSceneSourceError("virtual cell at " + path_ + ": bad task in reply: " + e.what());
    }
  }
  void lay_out() override { (void)call({{"command", "lay-out"}}); }
  void clear() override { (void)call({{"command", "clear"}}); }
  bool latest(scene::SceneState& out) override {
    const nlohmann::json reply = call({{"command", "scene"}}, /*refusal_is_error=*/false);
    if (!reply.value("ok", false)) return false;
    return parse_scene(reply, out);
  }
  bool truth(scene::SceneState& out, bool& at_rest) override {
    const nlohmann::json reply = call({{"command", "truth"}}, false);
    if (!reply.value("ok", false)) return false;
    at_rest = reply.value("at_rest", false);
    return parse_scene(reply, out);
  }
  [[nodiscard]] std::string describe() const override { return "virtual cell at " + path_; }

 private:
  nlohmann::json call(const nlohmann::json& request, bool refusal_is_error = true) const {
    nlohmann::json reply;
    try {
      reply = control_request(path_, request, timeout_ms_);
    } catch (const ControlSocketError& e) {
      throw CellSceneSourceError("virtual cell at " + path_ + ": " + e.what());
    }
    if (refusal_is_error && !reply.value("ok", false))
      throw CellSceneSourceError("virtual cell at " + path_ + ": " +
                                 request.value("command", std::string("?")) + ": " +
                                 reply.value("error", std::string("refused")));
    return reply;
  }
  bool parse_scene(const nlohmann::json& reply, scene::SceneState& out) const {
    try {
      out = reply.at("scene").get<scene::SceneState>();
    } catch (const std::exception& e) {
      throw CellSceneSourceError("virtual cell at " + path_ + ": bad scene in reply: " + e.what());
    }
    return true;
  }

  std::string path_;
  int timeout_ms_;
};

}  // namespace

std::unique_ptr<CellSceneSource> make_local_cell_source(const std::string& cell_path,
                                                        std::uint64_t task_seed,
                                                        CellWorld::JointReader joints) {
  return std::make_unique<LocalCellSource>(cell_path, task_seed, std::move(joints));
}

std::unique_ptr<CellSceneSource> make_remote_cell_source(const std::string& socket_path,
                                                         int timeout_ms) {
  return std::make_unique<RemoteCellSource>(socket_path, timeout_ms);
}

}  // namespace rhp::app
