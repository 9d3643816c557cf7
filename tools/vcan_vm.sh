#!/usr/bin/env bash
# Runs a command inside a small qemu VM that has a real vcan0 interface and a V4L2 capture device
# (the kernel's vivid test driver), for hosts whose kernel has no CAN or V4L2 support (README
# "The arm over CAN"). The VM mounts this host's root read-only (9p), runs the command
# in `chroot /host`, with scratch space in /run/tmp (a tmpfs; $TMPDIR); the command's exit status is this script's.
#
#   tools/vcan_vm.sh [--cache DIR] [--timeout S] -- COMMAND [ARGS...]
#
# DIR (default: build/vcan-vm) caches the Debian kernel package (newest linux-image-6.1.0-*-amd64
# known to apt, fetched with `apt-get download`) and the initramfs. Needs, as root on Debian 12:
# qemu-system-x86 busybox-static cpio kmod (tools/install_deps.sh). Any failure to fetch, boot or
# run is a non-zero exit: a CI run without a working VM fails, it does not skip.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cache="$root/build/vcan-vm"
timeout_s=600
while (($#)); do
  case "$1" in
    --cache) cache=$2; shift 2 ;;
    --timeout) timeout_s=$2; shift 2 ;;
    --) shift; break ;;
    *) echo "vcan_vm: unknown option $1" >&2; exit 2 ;;
  esac
done
(($#)) || { echo "usage: tools/vcan_vm.sh [--cache DIR] [--timeout S] -- COMMAND [ARGS...]" >&2; exit 2; }

die() { echo "vcan_vm: $*" >&2; exit 1; }
for tool in qemu-system-x86_64 cpio apt-get dpkg gzip; do
  command -v "$tool" >/dev/null || die "$tool not found (run tools/install_deps.sh)"
done
busybox=/bin/busybox
[[ -x $busybox ]] || die "$busybox not found (package busybox-static)"
mkdir -p "$cache"
cache=$(cd "$cache" && pwd)

# --- kernel: the newest linux-image-6.1.0-N-amd64 apt knows of, downloaded once --------------
kernel_dir="$cache/kernel"
if [[ ! -f "$kernel_dir/ok" ]]; then
  pick() { apt-cache search --names-only '^linux-image-6\.1\.0-[0-9]+-amd64$' | awk '{print $1}' | sort -V | tail -1; }
  pkg=$(pick)
  if [[ -z $pkg ]]; then
    DEBIAN_FRONTEND=noninteractive apt-get update -qq </dev/null || die "apt-get update failed"
    pkg=$(pick)
  fi
  [[ -n $pkg ]] || die "no linux-image-6.1.0-*-amd64 package known to apt"
  echo "vcan_vm: downloading $pkg"
  rm -rf "$kernel_dir" "$cache"/linux-image-*.deb
  (cd "$cache" && apt-get download -o APT::Sandbox::User=root "$pkg" </dev/null) || die "apt-get download $pkg failed"
  dpkg -x "$cache"/"$pkg"_*.deb "$kernel_dir" || die "cannot unpack $pkg"
  echo "$pkg" >"$kernel_dir/ok"
fi
vmlinuz=$(ls "$kernel_dir"/boot/vmlinuz-* | head -1)
moddir=$(ls -d "$kernel_dir"/lib/modules/* | head -1)
[[ -f $vmlinuz && -d $moddir ]] || die "kernel package in $kernel_dir is incomplete"

# --- modules: virtio/9p, CAN, and the vivid video test driver, each after its dependencies -----
# The VM's modules, each with every module it depends on, resolved from the kernel's modules.dep
# (written by depmod into the unpacked package) depth first, so that the list is in load order;
# init.sh insmods /modules/<name>.ko in the order of /modules/order. A module missing from
# modules.dep is assumed built in.
vm_modules=(virtio_ring virtio virtio_pci_legacy_dev virtio_pci_modern_dev virtio_pci 9pnet
            9pnet_virtio netfs fscache 9p can can-raw can-dev vcan vivid)
moddep="$moddir/modules.dep"
if [[ ! -s $moddep ]]; then
  command -v depmod >/dev/null || die "depmod not found (package kmod; run tools/install_deps.sh)"
  depmod -b "$kernel_dir" "$(basename "$moddir")" || die "depmod failed for $moddir"
fi
declare -A module_path=() module_deps=()
while IFS= read -r line; do
  path=${line%%:*}
  name=${path##*/}
  name=${name%%.ko*}
  module_path[${name//-/_}]=$path
  module_deps[$path]=${line#*:}
done <"$moddep"
declare -A module_listed=()
load_order=()  # "name path" (path relative to $moddir), dependencies first
add_module_path() {
  local path=$1 dep name
  [[ -z ${module_listed[$path]:-} ]] || return 0
  module_listed[$path]=1
  for dep in ${module_deps[$path]}; do add_module_path "$dep"; done
  name=${path##*/}
  load_order+=("${name%%.ko*} $path")
}
for m in "${vm_modules[@]}"; do
  path=${module_path[${m//-/_}]:-}
  if [[ -z $path ]]; then
    echo "vcan_vm: module $m not found (assumed built in)"
    continue
  fi
  add_module_path "$path"
done
[[ -n ${module_listed[${module_path[vivid]:-none}]:-} ]] || die "the kernel has no vivid module"

# --- initramfs: busybox + the modules above + tools/vcan/init.sh --------------------------------
# Rebuilt when init.sh or this script is newer, or the kernel or the module list changed
# ($initrd_modules records both for the initramfs built last).
initrd="$cache/initrd.gz"
initrd_modules="$cache/initrd.modules"
wanted_modules=$(echo "kernel $(basename "$moddir")"; printf '%s\n' "${load_order[@]}")
if [[ ! -f $initrd || "$root/tools/vcan/init.sh" -nt $initrd || "${BASH_SOURCE[0]}" -nt $initrd ||
      $(cat "$initrd_modules" 2>/dev/null) != "$wanted_modules" ]]; then
  stage=$(mktemp -d "$cache/initramfs.XXXXXX")
  trap 'rm -rf "$stage"' EXIT
  mkdir -p "$stage"/{bin,sbin,proc,sys,dev,host,tmp,modules}
  cp "$busybox" "$stage/bin/busybox"
  for applet in $("$busybox" --list); do
    [[ $applet == busybox ]] || ln -sf busybox "$stage/bin/$applet"
  done
  for entry in "${load_order[@]}"; do
    name=${entry%% *}
    f="$moddir/${entry#* }"
    case "$f" in
      *.xz) xz -dc "$f" >"$stage/modules/$name.ko" ;;
      *) cp "$f" "$stage/modules/$name.ko" ;;
    esac
    echo "$name" >>"$stage/modules/order"
  done
  cp "$root/tools/vcan/init.sh" "$stage/init"
  chmod +x "$stage/init"
  (cd "$stage" && find . | cpio -o -H newc --quiet | gzip -1) >"$initrd.tmp"
  mv "$initrd.tmp" "$initrd"
  echo "$wanted_modules" >"$initrd_modules"
  echo "vcan_vm: initramfs modules, in load order: ${load_order[*]%% *}"
  rm -rf "$stage"
  trap - EXIT
fi

# --- the command, as a script on the host's (read-only in the VM) file system -----------------
run_script="$cache/run-$$.sh"
console_log="$cache/console-$$.log"
{
  echo "#!/bin/sh"
  printf 'cd %q 2>/dev/null || cd /\n' "$PWD"
  printf 'export TMPDIR=/run/tmp TEST_TMPDIR=/run/tmp/ RHP_IN_VCAN_VM=1\n'
  printf 'exec'
  printf ' %q' "$@"
  printf '\n'
} >"$run_script"
trap 'rm -f "$run_script"' EXIT

# KVM only with hardware virtualisation (kvm_intel or kvm_amd): a /dev/kvm served by another
# backend (e.g. kvm_pvm, which runs only guest kernels built for it) hangs a stock Debian kernel
# before its first console line. RHP_VM_ACCEL=kvm|tcg overrides the choice.
accel=(-accel tcg,thread=multi)
case ${RHP_VM_ACCEL:-auto} in
  kvm) accel=(-accel kvm) ;;
  tcg) ;;
  auto)
    if [[ -w /dev/kvm ]] && { [[ -d /sys/module/kvm_intel ]] || [[ -d /sys/module/kvm_amd ]]; }; then
      accel=(-accel kvm)
    fi ;;
  *) die "RHP_VM_ACCEL must be kvm, tcg or auto, not '${RHP_VM_ACCEL}'" ;;
esac
echo "vcan_vm: booting $(basename "$vmlinuz") (${accel[*]}) to run: $*"
set +e
timeout "$timeout_s" qemu-system-x86_64 "${accel[@]}" -m 1024 -smp 2 -nographic -no-reboot \
  -kernel "$vmlinuz" -initrd "$initrd" \
  -append "console=ttyS0 quiet panic=-1 rhp_run=$run_script" \
  -virtfs local,path=/,mount_tag=host,security_model=none,readonly=on,multidevs=remap </dev/null 2>&1 | tee "$console_log"
qemu_status=${PIPESTATUS[0]}
set -e
status=$(tr -d '\r' <"$console_log" | sed -n 's/^RHP_VM_EXIT=\([0-9]*\)$/\1/p' | tail -1)
if [[ $status != 0 ]]; then
  # The console is long; repeat what explains a failure last, where a truncated log keeps it.
  echo "vcan_vm: failure lines of the console (the first 60):"
  tr -d '\r' <"$console_log" | sed 's/\x1b\[[0-9;]*m//g' |
    grep -E -A4 'Failure$|FAILED|^FAIL|: FAIL|fail:' | head -60 || true
fi
rm -f "$console_log"
if [[ -z $status ]]; then
  die "the VM did not report a result (qemu exit $qemu_status; timeout ${timeout_s}s) — boot or test failure"
fi
echo "vcan_vm: command exited with $status"
exit "$status"
