#!/usr/bin/env bash
# Eevee renders headless through Mesa's software OpenGL; a C compiler builds the core.
set -eu
need=()
command -v cc >/dev/null 2>&1 || need+=(gcc)
for lib in libEGL_mesa.so.0 libGL.so.1 libXi.so.6 libXxf86vm.so.1 libXfixes.so.3 libXrender.so.1 libSM.so.6 libxkbcommon.so.0; do
  ldconfig -p | grep -q "$lib" || need+=("$lib")
done
[ ${#need[@]} -eq 0 ] && exit 0
echo "installing system packages for: ${need[*]}"
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq gcc libegl-mesa0 libgl1-mesa-dri libegl1 libgl1 libxi6 libxxf86vm1 libxfixes3 libxrender1 libsm6 libxkbcommon0 >/dev/null
