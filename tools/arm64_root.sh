#!/usr/bin/env bash
# An arm64 Debian 12 file tree with its Python 3.11, numpy, pytest and hypothesis, for running the
# core's tests under qemu-user (make test-arm64): apt resolves and downloads the arm64 packages
# with a private configuration (this machine's apt setup is not touched), dpkg-deb unpacks them;
# nothing runs as arm64 while it is built.  qemu-user-static comes from this machine's apt.
#     tools/arm64_root.sh ROOT
set -eu
ROOT=$(realpath -m "${1:?usage: arm64_root.sh ROOT}")
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org}
PKGS="python3.11 python3-numpy python3-pytest python3-hypothesis"
[ -f "$ROOT/.complete" ] && exit 0

SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
if ! command -v qemu-aarch64-static >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1; then
  command -v apt-get >/dev/null 2>&1 || { echo "needs a Debian-like machine (apt-get)" >&2; exit 1; }
  echo "installing qemu-user-static"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq qemu-user-static >/dev/null
fi

APT="$ROOT.apt"
rm -rf "$ROOT" "$APT"
mkdir -p "$APT/lists/partial" "$APT/archives/partial" "$APT/none" "$ROOT"
: > "$APT/status"
KEY=/usr/share/keyrings/debian-archive-keyring.gpg
[ -f "$KEY" ] || { echo "no $KEY (apt-get install debian-archive-keyring)" >&2; exit 1; }
cat > "$APT/sources.list" <<SRC
deb [arch=arm64 signed-by=$KEY] $MIRROR/debian bookworm main
deb [arch=arm64 signed-by=$KEY] $MIRROR/debian bookworm-updates main
deb [arch=arm64 signed-by=$KEY] $MIRROR/debian-security bookworm-security main
SRC
opts=(-o "Dir::State::Lists=$APT/lists" -o "Dir::State::status=$APT/status" -o "Dir::Cache=$APT"
      -o "Dir::Cache::Archives=$APT/archives" -o "Dir::Cache::pkgcache=" -o "Dir::Cache::srcpkgcache="
      -o "Dir::Etc::SourceList=$APT/sources.list" -o "Dir::Etc::SourceParts=$APT/none"
      -o "Dir::Etc::Preferences=$APT/none" -o "Dir::Etc::PreferencesParts=$APT/none"
      -o "APT::Architecture=arm64" -o "APT::Architectures::=arm64" -o "APT::Install-Recommends=false"
      -o "APT::Sandbox::User=root" -o "Debug::NoLocking=1" -qq)
apt-get "${opts[@]}" update
apt-get "${opts[@]}" install -y --download-only $PKGS >/dev/null
n=0
for deb in "$APT"/archives/*.deb; do dpkg-deb -x "$deb" "$ROOT"; n=$((n + 1)); done
# what the packages' scripts would have done: the alternatives numpy loads BLAS and LAPACK through
for lib in blas/libblas.so.3 lapack/liblapack.so.3; do
  ln -sf "$lib" "$ROOT/usr/lib/aarch64-linux-gnu/${lib#*/}"
done
rm -rf "$APT"
[ -x "$ROOT/usr/bin/python3.11" ] || { echo "unpacked $n packages but no usr/bin/python3.11" >&2; exit 1; }
touch "$ROOT/.complete"
echo "arm64 root: $ROOT ($n packages)"
