#!/usr/bin/env bash
# Checks that ParaView reads a continua run's fields the way they are stored:
# opens DIR/fields.xdmf with ParaView's XDMF3 reader, goes to the last time step and
# compares the ranges ParaView reports for `pressure` (flow grid, point data) and
# `damage` (solid grid, point data) with min/max read by h5py from DIR/fields.h5.
#
# Usage: scripts/check-paraview.sh DIR
#
# Installs Debian's paraview and python3-h5py (apt-get, as root or with sudo) only if
# `pvpython` or h5py are missing: about 250 MB to download, 1.4 GB on disk, minutes.
# Reading data needs no X server. Exit status 0 only when both ranges match.
set -euo pipefail

usage() { echo "usage: $0 DIR   (DIR holds fields.xdmf and fields.h5 of a run)" >&2; exit 2; }
[ $# -eq 1 ] || usage
dir=$1
here=$(cd "$(dirname "$0")" && pwd)

[ -d "$dir" ] || { echo "check-paraview: $dir is not a directory" >&2; exit 1; }
for f in fields.xdmf fields.h5; do
  [ -f "$dir/$f" ] || { echo "check-paraview: $dir/$f is missing" >&2; exit 1; }
done

# pvpython runs Debian's system Python (/usr/bin/python3.x), so h5py must be Debian's
# python3-h5py (a pip/pyenv h5py is not on its path).
need=()
command -v pvpython >/dev/null 2>&1 || need+=(paraview)
/usr/bin/python3 -c 'import h5py' >/dev/null 2>&1 || need+=(python3-h5py)
if [ ${#need[@]} -gt 0 ]; then
  echo "check-paraview: installing ${need[*]} (Debian packages; paraview alone is about 250 MB and a few minutes)" >&2
  if [ "$(id -u)" -ne 0 ]; then sudo=sudo; else sudo=; fi
  $sudo apt-get update -qq
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
  command -v pvpython >/dev/null 2>&1 || { echo "check-paraview: pvpython is still missing after installing paraview" >&2; exit 1; }
fi

# Absolute path: Xdmf3ReaderS aborts (SIGABRT) on a bare file name in ParaView 5.11.
xdmf=$(cd "$dir" && pwd)/fields.xdmf
# No DISPLAY is needed to read data; unset it so a stale one cannot make pvpython fail.
exec env -u DISPLAY pvpython --no-mpi "$here/paraview/check_ranges.py" "$xdmf"
