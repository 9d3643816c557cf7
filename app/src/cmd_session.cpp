// `rhp session`: recorded sessions (docs/session-format.md).
//
//   rhp session check DIR [--json]        verify a session; exit 0 if sound (a torn tail is)
//   rhp session dump DIR STREAM           one line per record: offset, type, stamp, payload
//   rhp session export-video DIR OUT.avi  the camera stream as a video (+ OUT.avi.frames.csv)
//   rhp session export DIR --mcap FILE    every stream and the CAN log as an indexed MCAP file
//                                         for Foxglove (rhp/recording/mcap_export.h)
//
// check exit codes: 0 sound, 1 damaged or unreadable (the errors name file and offset), 2 usage.
#include <cstdint>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "rhp/app/command.h"
#include "rhp/recording/mcap_export.h"
#include "rhp/recording/session_reader.h"

namespace {

using namespace rhp::recording;

struct SessionOptions {
  std::string directory;
  std::string stream;
  std::string output;
  bool json = false;
  double fps = 0.0;
  std::string mcap;
  int jpeg_quality = 90;
};

int run_check(const SessionOptions& o) {
  const SessionReport report = check_session(o.directory);
  std::cout << (o.json ? report_json(report) + "\n" : format_report(report));
  return report.ok() ? 0 : 1;
}

int run_dump(const SessionOptions& o) {
  const std::optional<Stream> stream = parse_stream(o.stream);
  if (!stream) {
    std::cerr << "rhp.session: unknown stream '" << o.stream
              << "' (scene, decision, telemetry, command, events, camera)\n";
    return 2;
  }
  const Manifest manifest = read_manifest(o.directory);
  StreamReader reader(o.directory + "/" + manifest.stream_files.at(*stream));
  Record record;
  ReadResult result;
  while ((result = reader.next(record)) == ReadResult::kRecord) {
    std::cout << record.offset << " " << record.type << " " << record.stamp_ns << " ";
    if (is_json_stream(*stream)) {
      std::cout << record.payload << "\n";
    } else if (*stream == Stream::kDds) {
      const auto topic = dds_record_topic(record.type);
      std::cout << (topic                        ? topic->idl_type
                    : record.type == kDdsIdlType ? "idl"
                                                 : "unknown")
                << " " << record.payload.size() << " bytes\n";
    } else {
      CameraFrameHeader header;
      (void)decode_camera_header(record.payload, header);
      std::cout << "frame " << header.sequence << " captured " << header.capture_ns << " "
                << header.width << "x" << header.height << " "
                << record.payload.size() - kCameraHeaderBytes << " bytes\n";
    }
  }
  if (result == ReadResult::kTornTail) std::cerr << "rhp.session: " << reader.problem() << "\n";
  if (result == ReadResult::kCorrupt) {
    std::cerr << "rhp.session: error: " << reader.problem() << "\n";
    return 1;
  }
  return 0;
}

/// Decodes every camera frame into a video file; frame timing goes into a CSV beside it
/// (sequence, capture stamp, record stamp), since a video's own timing is a fixed rate.
int run_export_video(const SessionOptions& o) {
  const Manifest manifest = read_manifest(o.directory);
  StreamReader reader(o.directory + "/" + manifest.stream_files.at(Stream::kCamera));
  std::vector<Record> frames;
  Record record;
  ReadResult result;
  while ((result = reader.next(record)) == ReadResult::kRecord) frames.push_back(record);
  if (result == ReadResult::kCorrupt) {
    std::cerr << "rhp.session: error: " << reader.problem() << "\n";
    return 1;
  }
  if (frames.empty()) {
    std::cerr << "rhp.session: the session has no camera frames\n";
    return 1;
  }
  double fps = o.fps;
  if (fps <= 0.0) {
    // The mean rate over the recording; 30 Hz for a single frame.
    const double span_s =
        static_cast<double>(frames.back().stamp_ns - frames.front().stamp_ns) / 1e9;
    fps = frames.size() > 1 && span_s > 0 ? static_cast<double>(frames.size() - 1) / span_s : 30.0;
  }
  std::ofstream csv(o.output + ".frames.csv");
  csv << "frame_index,sequence,capture_ns,record_stamp_ns\n";
  std::unique_ptr<cv::VideoWriter> video;
  std::size_t written = 0;
  for (const Record& frame : frames) {
    CameraFrameHeader header;
    if (!decode_camera_header(frame.payload, header)) continue;
    const std::vector<unsigned char> encoded(frame.payload.begin() + kCameraHeaderBytes,
                                             frame.payload.end());
    const cv::Mat image = cv::imdecode(encoded, cv::IMREAD_COLOR);
    if (image.empty()) {
      std::cerr << "rhp.session: warning: frame " << header.sequence << " at offset "
                << frame.offset << " does not decode; skipped\n";
      continue;
    }
    if (!video) {
      video = std::make_unique<cv::VideoWriter>(
          o.output, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, image.size());
      if (!video->isOpened()) {
        std::cerr << "rhp.session: error: cannot open " << o.output << " for writing\n";
        return 1;
      }
    }
    video->write(image);
    csv << written << "," << header.sequence << "," << header.capture_ns << "," << frame.stamp_ns
        << "\n";
    ++written;
  }
  std::cout << "wrote " << written << " frames to " << o.output << " at " << fps
            << " fps; timing in " << o.output << ".frames.csv\n";
  return written > 0 ? 0 : 1;
}

/// Writes the session as MCAP; torn tails are exported up to the loss and listed (exit 0),
/// corruption is an error (exit 1, no file written).
int run_export(const SessionOptions& o) {
  McapExportOptions options;
  options.jpeg_quality = o.jpeg_quality;
  const McapExportReport report = export_mcap(o.directory, o.mcap, options);
  std::cout << format_export_report(report);
  return 0;
}

/// Runs a subcommand: its result is the exit code, an exception a message and exit code 1.
void guarded(const std::function<int()>& run) {
  try {
    rhp::app::set_exit_code(run());
  } catch (const std::exception& e) {
    std::cerr << "rhp.session: error: " << e.what() << "\n";
    rhp::app::set_exit_code(1);
  }
}

void setup_session(CLI::App& sub) {
  auto o = std::make_shared<SessionOptions>();
  sub.require_subcommand(1);

  CLI::App* check = sub.add_subcommand("check",
                                       "Verify a recorded session (framing, CRCs, "
                                       "stamps, manifest, CAN log)");
  check->add_option("dir", o->directory, "session directory")->required();
  check->add_flag("--json", o->json, "print the report as JSON");
  check->callback([o] { guarded([o] { return run_check(*o); }); });

  CLI::App* dump = sub.add_subcommand("dump", "Print a stream's records, one a line");
  dump->add_option("dir", o->directory, "session directory")->required();
  dump->add_option("stream", o->stream, "scene, decision, telemetry, command, events or camera")
      ->required();
  dump->callback([o] { guarded([o] { return run_dump(*o); }); });

  CLI::App* video = sub.add_subcommand("export-video", "Write the camera stream as a video");
  video->add_option("dir", o->directory, "session directory")->required();
  video->add_option("output", o->output, "video file (.avi, Motion JPEG)")->required();
  video->add_option("--fps", o->fps, "frame rate of the video; default: the recorded mean rate")
      ->check(CLI::Range(0.0, 1000.0));
  video->callback([o] { guarded([o] { return run_export_video(*o); }); });

  CLI::App* exporter = sub.add_subcommand(
      "export", "Write the session (camera, CAN, every stream) as an indexed MCAP file");
  exporter->add_option("dir", o->directory, "session directory")->required();
  exporter->add_option("--mcap", o->mcap, "MCAP file to write (Foxglove opens it)")->required();
  exporter
      ->add_option("--jpeg-quality", o->jpeg_quality,
                   "JPEG quality for frames recorded as PNG (JPEG frames are copied)")
      ->check(CLI::Range(1, 100));
  exporter->callback([o] { guarded([o] { return run_export(*o); }); });
}

const bool kRegistered = rhp::app::register_command(
    {"session", "Check, dump or export a recorded session", &setup_session});

}  // namespace
