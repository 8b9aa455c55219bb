#!/bin/busybox sh
# /init of the SocketCAN guest (run_guest_test.sh builds the initramfs): mount the kernel's file
# systems, load the CAN modules in the order the host wrote to /modules/order, bring up vcan0, run
# the static test binary and print one result line on the serial console, then power off.
# The host reads the line:  DRIVESIM_GUEST_RESULT status=pass|fail exit=N reason=...
/bin/busybox mount -t devtmpfs devtmpfs /dev
# The initramfs has no /dev/console node (made without root on the host): the kernel started us
# with no stdio, so take the console from devtmpfs.
exec </dev/console >/dev/console 2>&1
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mkdir -p /tmp

result() {
  echo "DRIVESIM_GUEST_RESULT status=$1 exit=$2 uptime_s=$(cut -d' ' -f1 /proc/uptime) reason=$3"
  sync
  poweroff -f
  echo o >/proc/sysrq-trigger  # poweroff refused: the kernel's own power-off
  sleep 10
}

echo "DRIVESIM_GUEST_BOOTED kernel=$(uname -r) uptime_s=$(cut -d' ' -f1 /proc/uptime)"
for m in $(cat /modules/order); do
  insmod "/modules/$m.ko" || result fail 1 "insmod-$m-failed"
done
ip link set lo up
# busybox's ip cannot make a vcan link: the test binary creates vcan0 itself over rtnetlink.

args=$(cat /args 2>/dev/null)
# shellcheck disable=SC2086  # the extra arguments are words
{
  /socketcan_guest_test --gtest_color=no $args
  echo $? >/tmp/rc
} 2>&1 | tee /tmp/test.log
rc=$(cat /tmp/rc)
[ "$rc" -eq 0 ] || result fail "$rc" test-binary-failed
# This kernel has CAN and vcan: a case that skipped here did not test what it is for.
skipped=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) tests\{0,1\}, listed below:.*/\1/p' /tmp/test.log)
[ -z "$skipped" ] || result fail 0 "$skipped-tests-skipped-in-the-guest"
grep -q '^\[  PASSED  \] [1-9]' /tmp/test.log || result fail 0 no-test-ran
result pass 0 all-tests-passed
