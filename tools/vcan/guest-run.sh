#!/bin/sh
# The test inside the vcan guest (chrooted into the cached rootfs by guest-init): a real
# SocketCAN vcan0, then the ROS-free DBW check (dbw_socketcan_check.py) from the run's
# source disk at /opt/eco. Its last line, ECO_VCAN_RESULT {json}, is what tools/vcan-test
# reads from the serial console.
set -u
fail() {
  echo "ECO_VCAN_RESULT {\"verdict\": \"FAIL\", \"error\": \"guest-run: $1\"}"
  exit 1
}
echo "guest-run: kernel $(uname -r), $(nproc) CPUs, uptime $(cut -d' ' -f1 /proc/uptime) s"
# multiprocessing's locks and events need a POSIX shared-memory mount
mkdir -p /dev/shm
mount -t tmpfs -o mode=1777 tmpfs /dev/shm || fail "cannot mount /dev/shm"
# can-raw is not autoloaded from the chroot: without it python-can fails with errno 97
modprobe vcan || fail "modprobe vcan failed"
modprobe can-raw || fail "modprobe can-raw failed"
ip link add dev vcan0 type vcan || fail "ip link add vcan0 failed"
ip link set up vcan0 || fail "ip link set up vcan0 failed"
# the receive buffers the check asks for (8 MB) need a larger ceiling than the default
echo 16777216 > /proc/sys/net/core/rmem_max
echo "guest-run: vcan0 up at uptime $(cut -d' ' -f1 /proc/uptime) s"
cd /opt/eco || fail "no /opt/eco"
PYTHONPATH=/opt/eco/src/dbw_can_bridge:/opt/eco/src/eco_control_pkg:/opt/eco/src/eco_common
export PYTHONPATH PYTHONDONTWRITEBYTECODE=1
# shellcheck disable=SC2046 # check-args holds several words on purpose
python3 -u /opt/eco/dbw_socketcan_check.py --interface socketcan --channel vcan0 \
  --calibration /opt/eco/host-calibration.json $(cat /opt/eco/check-args 2>/dev/null)
status=$?
echo "guest-run: vcan0 $(ip -s link show vcan0 | tr -s ' \n' ' ')"
echo "guest-run: check exited with $status at uptime $(cut -d' ' -f1 /proc/uptime) s"
exit "$status"
