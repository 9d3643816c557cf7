#!/usr/bin/env bash
# Creates the DDS Security material of one test cell with openssl:
#   tools/dds_security.sh OUTDIR [DOMAIN_MIN DOMAIN_MAX]      domains default 0..230
# OUTDIR receives
#   ca_cert.pem ca_key.pem          the cell's CA: signs the identities (identity CA) and the
#                                   governance and permissions documents (permissions CA)
#   <who>_cert.pem <who>_key.pem    identities of daemon, operator, observer (EC P-256)
#   governance.xml/.p7s             signed governance: authenticated participants only; discovery
#                                   and liveliness signed; every topic access-controlled, its
#                                   metadata signed and its payload encrypted
#   <who>_permissions.xml/.p7s      signed permissions:
#       daemon    publishes SceneState, PlannerDecision, ArmTelemetry, Health; subscribes Command
#       operator  publishes Command; subscribes every topic
#       observer  subscribes every topic; publishes nothing (so it cannot send a Command)
#   <who>.yaml                      the `dds:` security subsection for that identity
# Every run makes a new CA: two OUTDIRs are two cells whose participants do not trust each other.
set -euo pipefail
if [[ $# -lt 1 || $# -gt 3 ]]; then
  echo "usage: $0 OUTDIR [DOMAIN_MIN DOMAIN_MAX]" >&2
  exit 2
fi
out=$1
domain_min=${2:-0}
domain_max=${3:-230}
mkdir -p "$out"
cd "$out"

openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out ca_key.pem 2>/dev/null
openssl req -x509 -new -key ca_key.pem -sha256 -days 3650 -subj "/O=rhp/CN=rhp cell CA" \
  -out ca_cert.pem 2>/dev/null

for who in daemon operator observer; do
  openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "${who}_key.pem" 2>/dev/null
  openssl req -new -key "${who}_key.pem" -subj "/O=rhp/CN=${who}" -out "${who}.csr" 2>/dev/null
  openssl x509 -req -in "${who}.csr" -CA ca_cert.pem -CAkey ca_key.pem -CAcreateserial \
    -sha256 -days 3650 -out "${who}_cert.pem" 2>/dev/null
  rm -f "${who}.csr"
done
rm -f ca_cert.srl

domains="<domains><id_range><min>${domain_min}</min><max>${domain_max}</max></id_range></domains>"

cat > governance.xml <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170801/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      ${domains}
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>SIGN</discovery_protection_kind>
      <liveliness_protection_kind>SIGN</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>false</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>SIGN</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML

topics() { for t in "$@"; do printf '<topic>%s</topic>' "$t"; done; }
all_topics=$(topics SceneState PlannerDecision ArmTelemetry Command Health)

permissions() {  # who publish_xml subscribe_xml
  local who=$1 publish=$2 subscribe=$3
  cat > "${who}_permissions.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170801/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="${who}">
      <subject_name>CN=${who},O=rhp</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2045-01-01T00:00:00</not_after></validity>
      <allow_rule>
        ${domains}
        ${publish}
        ${subscribe}
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
}
permissions daemon \
  "<publish><topics>$(topics SceneState PlannerDecision ArmTelemetry Health)</topics></publish>" \
  "<subscribe><topics>$(topics Command)</topics></subscribe>"
permissions operator \
  "<publish><topics>$(topics Command)</topics></publish>" \
  "<subscribe><topics>${all_topics}</topics></subscribe>"
# No publish rule at all: a deny rule on publishing would also refuse creating the topic.
permissions observer "" "<subscribe><topics>${all_topics}</topics></subscribe>"

for doc in governance daemon_permissions operator_permissions observer_permissions; do
  openssl smime -sign -text -in "${doc}.xml" -out "${doc}.p7s" -signer ca_cert.pem \
    -inkey ca_key.pem
done

for who in daemon operator observer; do
  cat > "${who}.yaml" <<YAML
dds:
  security:
    identity_ca: ca_cert.pem
    identity_certificate: ${who}_cert.pem
    private_key: ${who}_key.pem
    permissions_ca: ca_cert.pem
    governance: governance.p7s
    permissions: ${who}_permissions.p7s
YAML
done
chmod 600 ./*_key.pem
echo "DDS Security material for daemon, operator, observer in $(pwd)"
