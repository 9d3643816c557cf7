#include "rhp/hal/canopen/sdo_client.h"

#include <cstdio>

namespace rhp::hal::canopen {
namespace {

std::string where(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "node %u 0x%04X:%02X", node, index, sub);
  return buf;
}

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%08X", v);
  return buf;
}

}  // namespace

SdoClient::SdoClient(can::CanBus& bus, std::chrono::milliseconds timeout)
    : bus_(bus), timeout_(timeout) {
  bus_.set_filters({can::CanFilter{kCobSdoTx, 0x780}});
}

SdoResult SdoClient::download(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                              std::uint32_t value, std::uint8_t size) {
  return transfer(encode_sdo_download(node, index, sub, value, size), false);
}

SdoResult SdoClient::upload(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
  return transfer(encode_sdo_upload_request(node, index, sub), true);
}

SdoResult SdoClient::transfer(const CanFrame& request, bool upload) {
  const std::uint8_t node = node_of(request.id);
  const std::uint16_t index = get_u16(&request.data[1]);
  const std::uint8_t sub = request.data[3];
  SdoResult result;
  CanFrame stale;
  while (bus_.receive(stale)) {
  }  // replies to earlier, timed-out requests
  if (bus_.send(request) != can::SendStatus::kOk) {
    result.abort_code = kAbortGeneral;
    result.error = where(node, index, sub) + ": request could not be sent (bus queue full or down)";
    return result;
  }
  const auto deadline = std::chrono::steady_clock::now() + timeout_;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() < 0) break;
    if (!bus_.wait_readable(static_cast<int>(left.count()) + 1)) continue;
    CanFrame frame;
    while (bus_.receive(frame)) {
      const auto msg = decode_sdo(frame);
      if (!msg || msg->node != node || function_of(frame.id) != kCobSdoTx) continue;
      if (msg->index != index || msg->subindex != sub) continue;
      if (msg->kind == SdoKind::kAbort) {
        result.abort_code = msg->abort_code;
        result.error = where(node, index, sub) + ": aborted " + hex32(msg->abort_code) + " (" +
                       sdo_abort_text(msg->abort_code) + ")";
        return result;
      }
      if (upload && msg->kind == SdoKind::kUploadReply) {
        result.ok = true;
        result.value = msg->value;
        return result;
      }
      if (!upload && msg->kind == SdoKind::kDownloadReply) {
        result.ok = true;
        return result;
      }
      result.abort_code = kAbortCommand;
      result.error = where(node, index, sub) + ": unexpected reply command 0x" +
                     hex32(msg->command).substr(8) + " (segmented transfers are not supported)";
      (void)bus_.send(encode_sdo_abort(node, index, sub, kAbortCommand, true));
      return result;
    }
  }
  (void)bus_.send(encode_sdo_abort(node, index, sub, kAbortTimeout, true));
  result.abort_code = kAbortTimeout;
  result.error = where(node, index, sub) + ": no reply within " + std::to_string(timeout_.count()) +
                 " ms (" + sdo_abort_text(kAbortTimeout) + ")";
  return result;
}

}  // namespace rhp::hal::canopen
