#!/usr/bin/env bash
# System packages the build and the tests need (Debian/Ubuntu names), installed with apt-get only
# when missing; each group that is missing is named, with why, before anything is installed.
# `make sysdeps` runs this step alone; `make venv` (so `make test` and `make demo`) runs it first.
set -eu

groups=()      # "packages|why" for each missing group
missing_libs() { for lib in "$@"; do ldconfig -p | grep -q "$lib" || echo "$lib"; done; }

command -v cc >/dev/null 2>&1 || groups+=("gcc|a C compiler, to build the C core (rayvolume_core)")
[ -z "$(missing_libs libEGL_mesa.so.0 libEGL.so.1 libGL.so.1)" ] ||
  groups+=("libegl-mesa0 libgl1-mesa-dri libegl1 libgl1|Mesa's software OpenGL, so that Eevee renders headless (tests, make demo)")
[ -z "$(missing_libs libXi.so.6 libXxf86vm.so.1 libXfixes.so.3 libXrender.so.1 libSM.so.6 libxkbcommon.so.0)" ] ||
  groups+=("libxi6 libxxf86vm1 libxfixes3 libxrender1 libsm6 libxkbcommon0|X11 and keyboard client libraries that the bpy wheel links against")

if [ ${#groups[@]} -eq 0 ]; then
  echo "system packages: all present"
  exit 0
fi

echo "system packages to install with apt-get:"
pkgs=()
for g in "${groups[@]}"; do
  echo "  ${g%%|*}: ${g#*|}"
  read -r -a p <<<"${g%%|*}"
  pkgs+=("${p[@]}")
done
if ! command -v apt-get >/dev/null 2>&1; then
  echo "no apt-get on this system: install the equivalents of the packages above, then run make again" >&2
  exit 1
fi
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq "${pkgs[@]}" >/dev/null
echo "system packages: installed ${pkgs[*]}"
