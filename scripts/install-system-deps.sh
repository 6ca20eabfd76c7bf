#!/usr/bin/env bash
# Installs the Debian packages the build and the tests need, only if they are missing:
# a C toolchain and pkg-config (for -sys crates), libhdf5-dev (the recorder's HDF5
# library, found through pkg-config) and hdf5-tools (h5dump, which the tests use to
# check that a recorder's file is readable).
set -euo pipefail

need=()
command -v cc >/dev/null 2>&1 || need+=(gcc libc6-dev)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)
dpkg -s libhdf5-dev >/dev/null 2>&1 || need+=(libhdf5-dev)
command -v h5dump >/dev/null 2>&1 || need+=(hdf5-tools)

if [ ${#need[@]} -gt 0 ]; then
  echo "installing: ${need[*]}" >&2
  if [ "$(id -u)" -ne 0 ]; then sudo=sudo; else sudo=; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}"
fi
command -v cargo >/dev/null 2>&1 || { echo "cargo is not installed: install the Rust toolchain (rustup) first" >&2; exit 1; }
