#!/usr/bin/env bash
# Installs every Debian package occwm needs to build, test and run its PyTorch reference.
# Idempotent: packages already present are skipped, so a second run only checks.
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git clang libclang-rt-14-dev clang-format
  # C++ libraries
  libeigen3-dev libflatbuffers-dev flatbuffers-compiler libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev libomp-dev libcli11-dev nlohmann-json3-dev
  libzstd-dev zstd zlib1g-dev libpng-dev libssl-dev
  # the Python binding of the runtime
  pybind11-dev python3-dev
  # PyTorch reference and its tests (used through /usr/bin/python3)
  python3 python3-numpy python3-torch python3-flatbuffers python3-zstandard python3-pytest
  libopenblas0-pthread
  # the ROS 1 node (ros/): roscpp, tf2, the message headers and generators, roscore, rosbag and
  # rospy for its test
  libroscpp-dev libstd-msgs-dev libsensor-msgs-dev libvisualization-msgs-dev libgeometry-msgs-dev
  libtf2-ros-dev libtf2-msgs-dev ros-std-msgs python3-gencpp python3-genpy python3-genmsg
  python3-roslaunch python3-rospy python3-rosbag python3-tf2-msgs python3-geometry-msgs
  python3-std-msgs
)

missing=()
for p in "${PACKAGES[@]}"; do
  # No pipeline into `grep -q`: under pipefail an early-exiting reader can fail the writer.
  if [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)" != "install ok installed" ]; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
