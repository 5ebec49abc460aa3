#!/usr/bin/env bash
# Wine (64-bit) from this machine's apt, to run the Windows build of the core's test driver
# (make test-windows).  No Windows Python is needed: the driver is a plain .exe.
set -eu
command -v wine64 >/dev/null 2>&1 || [ -x /usr/lib/wine/wine64 ] && exit 0
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
echo "installing wine64"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends wine64 >/dev/null
