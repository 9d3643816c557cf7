#pragma once
// The `dds:` section of the cell file (config/cell.yaml): which DDS domain the cell's topics
// live in, the cell's id (the key of every sample it publishes), the network interface, unicast
// peers, and optional DDS Security (the builtin PKI-DH authentication, access control and
// cryptography plugins of Cyclone DDS).
//
// Every key is optional except that `security:`, when present, needs all six of its files.
// Values are checked at load time: a bad value throws config::ConfigError naming the file, line,
// key, value and allowed range; a security file that does not exist is named with its resolved
// path. Relative security paths are relative to the directory of the configuration file.

#include <optional>
#include <string>
#include <vector>

#include "rhp/config/reader.h"

namespace rhp::hal::dds {

/// Files of DDS Security, as absolute paths (PEM certificates and keys, S/MIME-signed XML).
struct DdsSecurityFiles {
  std::string identity_ca;           ///< CA that signed every participant's identity
  std::string identity_certificate;  ///< this participant's certificate
  std::string private_key;           ///< this participant's private key (unencrypted PEM)
  std::string permissions_ca;        ///< CA that signed governance and permissions
  std::string governance;            ///< signed governance document (.p7s)
  std::string permissions;           ///< signed permissions document of this participant (.p7s)
};

struct DdsSettings {
  /// DDS domain on the wire (0..230: the RTPS port mapping's limit).
  int domain_id = 0;
  /// Key of every sample this cell publishes and the cell a Command must name.
  std::string cell_id = "cell-1";
  /// Interface name or address Cyclone binds to ("lo" for a cell on one host and for tests).
  std::string network_interface = "lo";
  /// Unicast discovery peers (addresses). Discovery never relies on multicast: containers and
  /// the loopback interface do not carry it.
  std::vector<std::string> peers = {"127.0.0.1"};
  std::optional<DdsSecurityFiles> security;
};

/// Reads `dds:` from an already loaded root (absent: the defaults). Throws config::ConfigError.
[[nodiscard]] DdsSettings read_dds_settings(const config::Reader& root);
/// Loads the cell file at `path` and reads its `dds:` section. Throws config::ConfigError.
[[nodiscard]] DdsSettings load_dds_settings(const std::string& path);

/// Longest cell id (the IDL bound of the key).
inline constexpr std::size_t kMaxCellIdLength = 63;

/// The Cyclone DDS XML configuration of one participant with these settings: the interface,
/// multicast off, unicast discovery to the peers over automatically chosen participant indices,
/// the wire domain id as ExternalDomainId (so several in-process domain instances, each with its
/// own security identity, can share one wire domain) and the Security section if configured.
[[nodiscard]] std::string cyclone_xml(const DdsSettings& settings);

}  // namespace rhp::hal::dds
