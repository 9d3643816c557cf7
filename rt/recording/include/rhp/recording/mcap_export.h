#pragma once
// A recorded session as an MCAP file for Foxglove (mcap_writer.h; `rhp session export --mcap`).
//
// Channels, one per stream, every message JSON (message encoding "json") with a JSON schema:
//
//   /camera     foxglove.CompressedImage: timestamp (capture time), frame_id "camera", format
//               "jpeg", data = the JPEG bytes in base64 (JPEG frames as recorded, PNG frames
//               re-encoded to JPEG); publish_time = the capture time
//   /can        rhp.CanFrame, one message per frame of the CAN log (all interfaces)
//   /scene /decision /telemetry /command /events
//               the record's JSON payload verbatim (rhp.Scene, rhp.Decision, ...)
//   /dds/SceneState /dds/PlannerDecision /dds/ArmTelemetry /dds/Health
//               the samples rhpd published on DDS, as they went on the wire: message encoding
//               "cdr", schema encoding "omgidl" with the IDL the session recorded (dds stream)
//               and the type's name (rhp_dds::SceneState, ...); one channel per topic present
//
// A Metadata record "rhp.session" carries the manifest's provenance (software version, model
// hash, clock facts).
//
// Time. log_time is wall-clock ns since the Unix epoch, as Foxglove expects: the record's stamp
// on the session's runtime (monotonic) clock plus the manifest's clock.wall_minus_runtime_ns.
// The CAN log's stamps were shifted by the CAN logger's own offset (can.log.time): it is
// subtracted to get back to the runtime clock, then the manifest's offset is added, so every
// channel shares one time base. Messages are written in log_time order, merged across streams
// (each stream's stamps never decrease; where they do, the indexes still locate every message).
//
// Torn tails (a partial last record, a CAN log's last line without its newline) are exported up
// to the loss and reported; corruption (a damaged record, a malformed CAN line) throws
// SessionError naming the file and offset or line, and no output file is left behind.

#include <cstdint>
#include <string>
#include <vector>

namespace rhp::recording {

struct McapExportOptions {
  int jpeg_quality = 90;               ///< for frames re-encoded to JPEG (PNG frames), 1..100
  std::size_t chunk_bytes = 1u << 20;  ///< a chunk's records, before it is closed
};

struct McapChannelCount {
  std::string topic;
  std::uint64_t messages = 0;
};

struct McapExportReport {
  std::string output;
  std::vector<McapChannelCount> channels;  ///< in channel id order
  std::uint64_t messages = 0;
  std::uint32_t chunks = 0;
  std::uint64_t bytes = 0;
  /// What the export could not include: torn tails, each naming the file and offset or line.
  std::vector<std::string> losses;
  /// Frames that did not decode and were skipped, an unclean close, a missing can.log.time.
  std::vector<std::string> warnings;
};

/// Exports session `directory` to `output` (written as "<output>.tmp", renamed when complete).
/// Throws SessionError on an unreadable manifest, a corrupt stream or CAN log, or a write error.
[[nodiscard]] McapExportReport export_mcap(const std::string& directory, const std::string& output,
                                           const McapExportOptions& options = {});

/// Human-readable report: messages per channel, then each loss and warning.
[[nodiscard]] std::string format_export_report(const McapExportReport& report);

/// Base64 (RFC 4648, with padding) of `size` bytes, appended to `out`.
void append_base64(const void* data, std::size_t size, std::string& out);

}  // namespace rhp::recording
