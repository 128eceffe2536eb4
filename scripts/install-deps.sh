#!/usr/bin/env bash
# Installs every Debian 12 (bookworm) package vinsm needs. Idempotent: packages already present
# are skipped by apt-get. Run as root (or with sudo available).
#   scripts/install-deps.sh          core + tests + benchmarks + plots + ROS 1 (bag reader, node)
#   scripts/install-deps.sh --no-ros the same without the ROS 1 packages
set -euo pipefail

with_ros=1
for arg in "$@"; do
  case "$arg" in
    --no-ros) with_ros=0 ;;
    *) echo "install-deps.sh: unknown argument '$arg'" >&2; exit 2 ;;
  esac
done

packages=(
  build-essential cmake git pkg-config
  libsqlite3-dev libzstd-dev liblz4-dev libbz2-dev  # bags: rosbag2 SQLite3, MCAP / ROS 1 chunks
  libeigen3-dev libceres-dev libgoogle-glog-dev libopencv-dev libyaml-cpp-dev
  libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev libspdlog-dev libfmt-dev
  python3-matplotlib python3-numpy
  clang libclang-rt-14-dev  # libFuzzer for the fuzz stage of scripts/test.sh
)
if [[ $with_ros == 1 ]]; then
  packages+=(
    librosbag-dev librosbag-storage-dev libroscpp-dev libsensor-msgs-dev libnav-msgs-dev
    libgeometry-msgs-dev libstd-msgs-dev libtf2-ros-dev libtf2-msgs-dev libcv-bridge-dev
    libvisualization-msgs-dev ros-base-dev rosbash ros-core-dev python3-rosbag python3-rospy
    catkin
  )
fi

SUDO=""
if [[ $(id -u) != 0 ]]; then SUDO="sudo"; fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} == 0 ]]; then
  echo "install-deps.sh: all ${#packages[@]} packages already installed"
  exit 0
fi

echo "install-deps.sh: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
