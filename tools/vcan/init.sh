#!/bin/sh
# PID 1 of the test VM (tools/vcan_vm.sh puts it into the initramfs as /init).
# Loads the virtio/9p, CAN and vivid (virtual V4L2 camera: /dev/video*) modules, creates vcan0,
# mounts the host's root read-only over 9p,
# runs the script named by rhp_run= on the kernel command line inside `chroot /host`, prints
# RHP_VM_EXIT=<status> (the harness's only success signal) and powers off.
export PATH=/bin:/sbin:/usr/bin:/usr/sbin
mkdir -p /proc /sys /dev /host /tmp
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
# /modules/order: the modules vcan_vm.sh staged, one name a line, in load order (virtio/9p, CAN,
# then vivid after its media dependencies).
while read -r m; do
  insmod "/modules/$m.ko" || echo "rhp-vm: insmod $m failed"
done </modules/order
if ! mount -t 9p -o trans=virtio,version=9p2000.L,ro host /host; then
  echo "rhp-vm: cannot mount the host root over 9p"
  echo "RHP_VM_EXIT=90"
  poweroff -f
fi
# The command script lives on the host; copy it before a tmpfs hides the host's /run. The
# host's /tmp stays visible (read-only): scratch space is /run/tmp ($TMPDIR, $TEST_TMPDIR).
run=$(sed -n 's/.*rhp_run=\([^ ]*\).*/\1/p' /proc/cmdline)
cp "/host$run" /rhp-run.sh || { echo "rhp-vm: cannot read $run"; echo "RHP_VM_EXIT=93"; poweroff -f; }
mount -t proc proc /host/proc
mount -t sysfs sys /host/sys
mount -t devtmpfs dev /host/dev
mount -t tmpfs run /host/run
mkdir -p /host/run/tmp
cp /rhp-run.sh /host/run/rhp-run.sh
if ! ip link add dev vcan0 type vcan 2>/dev/null; then
  chroot /host ip link add dev vcan0 type vcan || { echo "rhp-vm: cannot create vcan0"; echo "RHP_VM_EXIT=91"; poweroff -f; }
fi
ip link set up vcan0 2>/dev/null || chroot /host ip link set up vcan0
ip link set up lo 2>/dev/null
echo "rhp-vm: vcan0 up; video nodes: $(ls /dev/video* 2>/dev/null | tr '\n' ' '); running $run"
chroot /host /bin/sh /run/rhp-run.sh
echo "RHP_VM_EXIT=$?"
sync
poweroff -f
