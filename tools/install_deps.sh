#!/usr/bin/env bash
# Installs the Debian 12 packages rhp needs, non-interactively, and only those that are missing.
# A second run installs nothing.
set -euo pipefail

packages=(
  # build tools
  build-essential cmake ninja-build pkg-config git clang-format clang-tidy
  # libraries
  libode-dev libeigen3-dev libfcl-dev libccd-dev libopencv-dev libopencv-contrib-dev
  libtorch-dev cyclonedds-dev cyclonedds-tools libyaml-cpp-dev nlohmann-json3-dev
  libcli11-dev libspdlog-dev libgtest-dev libgmock-dev libbenchmark-dev
  # rhpd under systemd: sd_notify readiness and watchdog
  libsystemd-dev
  # the kernel's build configuration (/proc/config.gz): how it preempts, for rt setup's report
  zlib1g-dev
  # CAN tools, the vcan VM, real-time measurement and load
  can-utils iproute2 qemu-system-x86 busybox-static cpio kmod rt-tests stress-ng
  # `mpirun -np K rhp collect|eval|...`: OpenMPI's library, headers and launcher
  libopenmpi-dev openmpi-bin
  # the evaluation matrix's table (tools/matrix_table.py)
  python3
  # DDS Security test material (tools/dds_security.sh)
  openssl
)

missing=()
for pkg in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$pkg")
done

if ((${#missing[@]} == 0)); then
  echo "install_deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install_deps: installing ${#missing[@]} missing packages: ${missing[*]}"
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" </dev/null
