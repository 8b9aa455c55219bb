#!/usr/bin/env bash
# Runs the static SocketCAN test binary inside a qemu guest on Debian's kernel, whose can, can-raw
# and vcan modules work where this host's kernel may have no CAN at all (docs/can-testing.md).
#
#   run_guest_test.sh --binary PATH --cache DIR --work DIR [--timeout S] [--accel tcg|kvm]
#                     [-- GTEST_ARGS...]
#
# 1. qemu-system-x86 from apt when missing (root), busybox-static's binary (installed, or
#    downloaded with apt-get download into the cache), the kernel package that
#    linux-image-amd64 depends on (apt-get download into the cache; reruns reuse it).
#    With CONFIG_PVH the kernel is decompressed here once and booted as an ELF (faster).
# 2. An initramfs (cpio newc, gzip): busybox, /init (init.sh beside this script), the CAN modules
#    decompressed and listed in dependency order, the test binary.
# 3. qemu-system-x86_64 -accel tcg, serial console on stdout (and in WORK/console.log), with a
#    timeout; the guest prints DRIVESIM_GUEST_RESULT status=pass|fail and powers off.
# Exit: 0 the guest's tests passed; 1 they failed or no result came; 77 (skip) only when qemu,
# busybox or the kernel cannot be had here (not root to install, apt has no answer).
set -u

here=$(cd "$(dirname "$0")" && pwd)
binary="" cache="" work="" timeout_s=300 accel=tcg
guest_args=()
usage() { sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --binary) binary=$2; shift 2 ;;
    --cache) cache=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --timeout) timeout_s=$2; shift 2 ;;
    --accel) accel=$2; shift 2 ;;
    --help | -h) usage; exit 0 ;;
    --) shift; guest_args=("$@"); break ;;
    *) echo "run_guest_test.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for v in binary cache work; do
  [ -n "${!v}" ] || { echo "run_guest_test.sh: --$v is required (see --help)" >&2; exit 2; }
done
[ -x "$binary" ] || { echo "FAIL: test binary '$binary' is missing or not executable"; exit 1; }

skip() { echo "SKIP: SocketCAN guest test not run: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }
now() { date +%s.%N; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
t_start=$(now)
mkdir -p "$cache" "$work" || fail "cannot create $cache or $work"
cache=$(cd "$cache" && pwd)
work=$(cd "$work" && pwd)

# ---- 1. What the guest needs --------------------------------------------------------------------
is_root() { [ "$(id -u)" -eq 0 ]; }
apt_updated=0
apt_update_once() {
  [ $apt_updated -eq 1 ] && return 0
  apt_updated=1
  is_root && apt-get update -q >"$work/apt-update.log" 2>&1
}
for tool in dpkg-deb apt-get apt-cache tar gzip; do
  command -v "$tool" >/dev/null || skip "'$tool' is not on this machine (a Debian host is needed)"
done

if ! command -v qemu-system-x86_64 >/dev/null; then
  is_root || skip "qemu-system-x86_64 is missing and only root may install it (apt-get install qemu-system-x86)"
  echo "installing qemu-system-x86 with apt-get"
  if ! DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
    -o DPkg::Lock::Timeout=120 qemu-system-x86 >"$work/apt-install.log" 2>&1; then
    apt_update_once
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      -o DPkg::Lock::Timeout=120 qemu-system-x86 >>"$work/apt-install.log" 2>&1 ||
      skip "apt-get install qemu-system-x86 failed: $(tail -n 1 "$work/apt-install.log")"
  fi
fi

# apt-get download of PACKAGE into the cache unless a .deb of it is there; prints the .deb.
fetch_deb() {
  local pkg=$1 deb
  deb=$(ls -t "$cache/${pkg}"_*.deb 2>/dev/null | head -n 1)
  if [ -z "$deb" ]; then
    (cd "$cache" && apt-get download -q "$pkg" >"$work/apt-download-$pkg.log" 2>&1) ||
      { apt_update_once && (cd "$cache" && apt-get download -q "$pkg" >>"$work/apt-download-$pkg.log" 2>&1); }
    deb=$(ls -t "$cache/${pkg}"_*.deb 2>/dev/null | head -n 1)
  fi
  [ -n "$deb" ] && echo "$deb"
}

# busybox for the guest: a static one (the guest has no libc). busybox-static's if installed,
# else its package's binary, downloaded (nothing installed on the host, no conflict with busybox).
if dpkg-query -W -f='${Status}' busybox-static 2>/dev/null | grep -q 'ok installed'; then
  busybox=/bin/busybox
else
  deb=$(fetch_deb busybox-static) || skip "busybox-static is not installed and apt-get download busybox-static failed: $(tail -n 1 "$work/apt-download-busybox-static.log" 2>/dev/null)"
  bbdir="$cache/busybox-static"
  if [ ! -x "$bbdir/bin/busybox" ] || [ "$deb" -nt "$bbdir/bin/busybox" ]; then
    rm -rf "$bbdir" && mkdir -p "$bbdir" && dpkg-deb -x "$deb" "$bbdir" || fail "cannot unpack $deb"
  fi
  busybox="$bbdir/bin/busybox"
fi
"$busybox" true 2>/dev/null || fail "$busybox does not run"

# The kernel: the package linux-image-amd64 depends on now (e.g. linux-image-6.1.0-58-amd64).
resolve_kernel() { apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-/ { print $2; exit }'; }
kpkg=$(resolve_kernel)
if [ -z "$kpkg" ]; then apt_update_once; kpkg=$(resolve_kernel); fi
if [ -n "$kpkg" ]; then
  kdeb=$(fetch_deb "$kpkg") || kdeb=""
else
  kdeb=""
fi
if [ -z "$kdeb" ]; then  # apt has no answer: a kernel fetched before will do
  kdeb=$(ls -t "$cache"/linux-image-*-amd64_*.deb 2>/dev/null | head -n 1)
  [ -n "$kdeb" ] || skip "cannot get Debian's kernel package (apt-cache depends linux-image-amd64 gave '${kpkg:-nothing}'; apt-get download: $(tail -n 1 "$work/apt-download-$kpkg.log" 2>/dev/null))"
  echo "note: apt could not resolve or fetch the current kernel; using the cached $(basename "$kdeb")"
fi
kname=$(basename "$kdeb" .deb)
for old in "$cache"/linux-image-*-amd64_*; do  # kernels linux-image-amd64 has moved on from
  case "$old" in "$cache/$kname" | "$kdeb") ;; *) rm -rf "$old" ;; esac
done
kdir="$cache/$kname"
if [ ! -f "$kdir/.unpacked" ]; then
  echo "unpacking $(basename "$kdeb") (the kernel and its CAN modules only)"
  rm -rf "$kdir" && mkdir -p "$kdir"
  dpkg-deb --fsys-tarfile "$kdeb" | tar -x -C "$kdir" --wildcards './boot/vmlinuz-*' './boot/config-*' \
    './lib/modules/*/modules.builtin' './lib/modules/*/kernel/net/can/*' \
    './lib/modules/*/kernel/drivers/net/can/*' \
    2>"$work/unpack.log" ||
    { rm -f "$kdeb"; fail "cannot unpack $kdeb (removed: the next run downloads it again): $(tail -n 1 "$work/unpack.log")"; }
  touch "$kdir/.unpacked"
fi
vmlinuz=$(ls "$kdir"/boot/vmlinuz-* 2>/dev/null | head -n 1)
[ -n "$vmlinuz" ] || skip "$kname has no /boot/vmlinuz-*"
# Emulated, decompressing the bzImage takes the guest seconds: with CONFIG_PVH qemu boots the
# uncompressed ELF kernel directly (PVH entry), so decompress it here once (about 5 s saved).
boot_kernel=$vmlinuz
if grep -q '^CONFIG_PVH=y' "$kdir"/boot/config-* 2>/dev/null; then
  elf="$kdir/vmlinux"
  if [ ! -s "$elf" ]; then
    for fmt in xz gzip zstd; do
      case $fmt in
        xz) magic='\xFD7zXZ\x00'; unpack() { xz -dc --single-stream 2>/dev/null; } ;;
        gzip) magic='\x1F\x8B\x08'; unpack() { gzip -dc 2>/dev/null; } ;;
        zstd) magic='\x28\xB5\x2F\xFD'; unpack() { zstd -dcq 2>/dev/null; } ;;
      esac
      off=$(LC_ALL=C grep -obUaP "$magic" "$vmlinuz" | head -n 1 | cut -d: -f1)
      [ -n "$off" ] || continue
      tail -c +$((off + 1)) "$vmlinuz" | unpack >"$elf.tmp"
      if [ "$(head -c 4 "$elf.tmp" | od -An -c | tr -d ' ')" = '177ELF' ]; then mv "$elf.tmp" "$elf"; break; fi
      rm -f "$elf.tmp"
    done
  fi
  [ -s "$elf" ] && boot_kernel=$elf
fi
modroot=$(ls -d "$kdir"/lib/modules/*/ | head -n 1)

# ---- 2. The initramfs ---------------------------------------------------------------------------
root="$work/root"
rm -rf "$root" && mkdir -p "$root"/{bin,dev,proc,sys,tmp,modules} || fail "cannot create $root"
cp "$busybox" "$root/bin/busybox" && cp "$here/init.sh" "$root/init" && chmod 755 "$root/init" &&
  cp "$binary" "$root/socketcan_guest_test" || fail "cannot fill $root"
printf '%s\n' "${guest_args[*]:-}" >"$root/args"

# Modules can-raw and vcan with what they depend on (the .modinfo depends= field), dependencies
# first; decompressed here, since busybox insmod takes a plain .ko; built-ins need nothing.
declare -A done_mod=()
order=()
mod_file() { find "$modroot" -name "$1.ko" -o -name "$1.ko.xz" -o -name "$1.ko.zst" -o -name "$1.ko.gz" | head -n 1; }
add_module() {
  local m=$1 alt f deps d
  [ -n "${done_mod[$m]:-}" ] && return 0
  done_mod[$m]=1
  alt=${m//_/-}
  if grep -qE "/(${m}|${m//-/_}|${alt})\.ko$" "$modroot/modules.builtin" 2>/dev/null; then return 0; fi
  f=$(mod_file "$m"); [ -n "$f" ] || f=$(mod_file "$alt"); [ -n "$f" ] || f=$(mod_file "${m//-/_}")
  [ -n "$f" ] || skip "$kname has no module '$m' (needed for vcan)"
  case "$f" in
    *.xz) xz -dc "$f" >"$root/modules/$m.ko" 2>/dev/null || "$busybox" xz -dc "$f" >"$root/modules/$m.ko" ;;
    *.zst) zstd -dcq "$f" >"$root/modules/$m.ko" ;;
    *.gz) gzip -dc "$f" >"$root/modules/$m.ko" ;;
    *) cp "$f" "$root/modules/$m.ko" ;;
  esac || fail "cannot decompress $f"
  deps=$(tr '\0' '\n' <"$root/modules/$m.ko" | sed -n 's/^depends=//p' | tr ',' ' ')
  for d in $deps; do add_module "$d"; done
  order+=("$m")
}
add_module can-raw
add_module vcan
printf '%s\n' "${order[@]}" >"$root/modules/order"
initrd="$work/initramfs.cpio.gz"
(cd "$root" && find . | "$busybox" cpio -o -H newc -R 0:0 2>/dev/null) | gzip -1 >"$initrd" ||
  fail "cannot build the initramfs"
t_ready=$(now)
echo "guest: $(basename "$vmlinuz") from $kname, booted as $([ "$boot_kernel" = "$vmlinuz" ] && echo bzImage || echo 'uncompressed ELF (PVH)'); modules in order: ${order[*]}; initramfs $(($(stat -c %s "$initrd") / 1024)) KiB; prepared in $(secs "$t_start" "$t_ready") s"

# ---- 3. Boot, test, read the result -------------------------------------------------------------
log="$work/console.log"
echo "booting: qemu-system-x86_64 -accel $accel (timeout ${timeout_s} s), console in $log"
echo "---- guest console ----"
t_boot=$(now)
timeout -k 5 "$timeout_s" qemu-system-x86_64 -accel "$accel" -m 512M -smp 1 -nodefaults \
  -display none -no-reboot -serial stdio -kernel "$boot_kernel" -initrd "$initrd" \
  -append "console=ttyS0 panic=-1 quiet loglevel=4" </dev/null 2>"$work/qemu.stderr" |
  sed -u 's/\r$//' | tee "$log"
qemu_rc=${PIPESTATUS[0]}
t_end=$(now)
echo "---- end of guest console ----"
[ -s "$work/qemu.stderr" ] && { echo "qemu said:"; cat "$work/qemu.stderr"; }
booted=$(grep -a '^DRIVESIM_GUEST_BOOTED' "$log" | tail -n 1 | sed -n 's/.*uptime_s=\([0-9.]*\).*/\1/p')
result=$(grep -a '^DRIVESIM_GUEST_RESULT' "$log" | tail -n 1)
uptime=$(echo "$result" | sed -n 's/.*uptime_s=\([0-9.]*\).*/\1/p')
echo "boot+test took $(secs "$t_boot" "$t_end") s wall (qemu $accel, start to power-off);" \
  "guest kernel uptime at /init ${booted:-?} s, at the result ${uptime:-?} s; preparation $(secs "$t_start" "$t_ready") s"
case "$result" in
  *status=pass*) echo "PASS: the SocketCAN tests passed in the guest ($result)"; exit 0 ;;
  *status=fail*) fail "the guest reports failure: $result" ;;
esac
[ "$qemu_rc" -eq 124 ] && fail "no result from the guest within ${timeout_s} s (timed out; console in $log)"
fail "no result line from the guest (qemu exit $qemu_rc; console in $log)"
