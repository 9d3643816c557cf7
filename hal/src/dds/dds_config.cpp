#include "rhp/hal/dds/dds_config.h"

#include <sys/stat.h>

#include <string_view>

namespace rhp::hal::dds {
namespace {

bool is_name_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
         c == '_' || c == '.';
}

/// A token of letters, digits and `extra`, 1..max_length characters.
bool is_token(std::string_view text, std::size_t max_length, std::string_view extra) {
  if (text.empty() || text.size() > max_length) return false;
  for (char c : text) {
    if (!is_name_char(c) && extra.find(c) == std::string_view::npos) return false;
  }
  return true;
}

std::string directory_of(const std::string& file) {
  const auto slash = file.find_last_of('/');
  return slash == std::string::npos ? std::string(".") : file.substr(0, slash);
}

bool is_regular_file(const std::string& path) {
  struct stat info {};
  return ::stat(path.c_str(), &info) == 0 && S_ISREG(info.st_mode);
}

std::string read_security_file(const config::Reader& section, const std::string& key,
                               const std::string& base_dir) {
  if (!section.has(key)) throw section.error(key, "required when `security:` is present");
  const std::string value = section.text(key, "");
  if (value.empty()) throw section.error(key, "must name a file, got an empty path");
  const std::string path = value.front() == '/' ? value : base_dir + "/" + value;
  if (!is_regular_file(path)) throw section.error(key, "file not found: '" + path + "'");
  return path;
}

std::vector<std::string> split_peers(const config::Reader& dds, const std::string& text) {
  std::vector<std::string> peers;
  std::size_t begin = 0;
  while (begin <= text.size()) {
    const auto comma = text.find(',', begin);
    const auto end = comma == std::string::npos ? text.size() : comma;
    std::string peer = text.substr(begin, end - begin);
    while (!peer.empty() && peer.front() == ' ') peer.erase(peer.begin());
    while (!peer.empty() && peer.back() == ' ') peer.pop_back();
    if (!is_token(peer, 255, ":[]")) {
      throw dds.error("peers", "'" + text +
                                   "' is not a comma-separated list of host names or addresses "
                                   "(each 1..255 of letters, digits, '.', '-', '_', ':', '[]')");
    }
    peers.push_back(peer);
    if (comma == std::string::npos) break;
    begin = comma + 1;
  }
  return peers;
}

std::string xml_escaped(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace

DdsSettings read_dds_settings(const config::Reader& root) {
  DdsSettings settings;
  const config::Reader dds = root.optional_section("dds");
  dds.reject_unknown_keys({"domain_id", "cell_id", "network_interface", "peers", "security"});
  settings.domain_id = dds.integer("domain_id", settings.domain_id, 0, 230);
  settings.cell_id = dds.text("cell_id", settings.cell_id);
  if (!is_token(settings.cell_id, kMaxCellIdLength, "")) {
    throw dds.error("cell_id", "'" + settings.cell_id + "' must be 1.." +
                                   std::to_string(kMaxCellIdLength) +
                                   " letters, digits, '-', '_' or '.'");
  }
  settings.network_interface = dds.text("network_interface", settings.network_interface);
  if (!is_token(settings.network_interface, 255, ":")) {
    throw dds.error("network_interface", "'" + settings.network_interface +
                                             "' must be an interface name or address (1..255 "
                                             "letters, digits, '.', '-', '_', ':')");
  }
  if (dds.has("peers")) settings.peers = split_peers(dds, dds.text("peers", ""));
  if (dds.has("security")) {
    const config::Reader security = dds.section("security");
    security.reject_unknown_keys({"identity_ca", "identity_certificate", "private_key",
                                  "permissions_ca", "governance", "permissions"});
    const std::string base_dir = directory_of(root.source());
    DdsSecurityFiles files;
    files.identity_ca = read_security_file(security, "identity_ca", base_dir);
    files.identity_certificate = read_security_file(security, "identity_certificate", base_dir);
    files.private_key = read_security_file(security, "private_key", base_dir);
    files.permissions_ca = read_security_file(security, "permissions_ca", base_dir);
    files.governance = read_security_file(security, "governance", base_dir);
    files.permissions = read_security_file(security, "permissions", base_dir);
    settings.security = files;
  }
  return settings;
}

DdsSettings load_dds_settings(const std::string& path) {
  return read_dds_settings(config::Reader::load_file(path));
}

std::string cyclone_xml(const DdsSettings& settings) {
  std::string xml = "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface ";
  const bool is_address =
      settings.network_interface.find_first_not_of("0123456789.:") == std::string::npos;
  xml += is_address ? "address=\"" : "name=\"";
  xml += xml_escaped(settings.network_interface) + "\"/></Interfaces>";
  xml += "<AllowMulticast>false</AllowMulticast></General>";
  // Unicast discovery: each participant takes a free participant index (its port), and the
  // peers are probed on the ports of indices 0..MaxAutoParticipantIndex. 30 leaves room for the
  // daemon, operators and observers of one host.
  xml += "<Discovery><ExternalDomainId>" + std::to_string(settings.domain_id) +
         "</ExternalDomainId><ParticipantIndex>auto</ParticipantIndex>"
         "<MaxAutoParticipantIndex>30</MaxAutoParticipantIndex><Peers>";
  for (const auto& peer : settings.peers) xml += "<Peer address=\"" + xml_escaped(peer) + "\"/>";
  xml += "</Peers></Discovery>";
  if (settings.security) {
    const DdsSecurityFiles& files = *settings.security;
    const auto file = [](const std::string& path) { return "file:" + xml_escaped(path); };
    xml += "<Security><Authentication><IdentityCA>" + file(files.identity_ca) +
           "</IdentityCA><IdentityCertificate>" + file(files.identity_certificate) +
           "</IdentityCertificate><PrivateKey>" + file(files.private_key) +
           "</PrivateKey></Authentication><AccessControl><PermissionsCA>" +
           file(files.permissions_ca) + "</PermissionsCA><Governance>" + file(files.governance) +
           "</Governance><Permissions>" + file(files.permissions) +
           "</Permissions></AccessControl><Cryptographic/></Security>";
  }
  xml += "</Domain></CycloneDDS>";
  return xml;
}

}  // namespace rhp::hal::dds
