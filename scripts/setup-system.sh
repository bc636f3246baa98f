#!/usr/bin/env bash
# Installs the system packages hfta needs (Debian 12). Idempotent; run as root or with sudo.
#   mesa-vulkan-drivers : lavapipe, a CPU Vulkan driver, so wgpu finds an adapter without a GPU
#   libvulkan1          : the Vulkan loader wgpu opens
# With --vision (the `vision` cargo feature: overhead camera, driver's view window):
#   libopencv-dev clang libclang-dev : OpenCV 4 and the libclang the opencv crate's bindings need
#   xvfb x11-apps imagemagick        : a virtual display for the window tests and a screenshot tool
# With --gamepad (the `gamepad` feature: gilrs):
#   libudev-dev pkg-config           : gilrs finds gamepads through udev
# With --gdal (the GeoJSON test reads hfta's output back with an independent reader):
#   gdal-bin                         : ogrinfo
set -euo pipefail
pkgs=(mesa-vulkan-drivers libvulkan1)
for arg in "$@"; do
  case "$arg" in
    --vision) pkgs+=(libopencv-dev clang libclang-dev xvfb x11-apps imagemagick) ;;
    --gamepad) pkgs+=(libudev-dev pkg-config) ;;
    --gdal) pkgs+=(gdal-bin) ;;
    *) echo "setup-system: unknown option $arg (expected --vision, --gamepad or --gdal)" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [[ ${#missing[@]} -eq 0 ]]; then
  echo "setup-system: all present (${pkgs[*]})"
  exit 0
fi
SUDO=""
[[ $(id -u) -ne 0 ]] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "setup-system: installed ${missing[*]}"
