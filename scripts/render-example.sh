#!/usr/bin/env bash
# Renders one PNG of the last time step of a continua run with ParaView: the solid's
# particles coloured by damage and moved by the displacement (Warp By Vector, scale in
# the annotation) on the left, the flow mesh coloured by pressure on the right.
#
# Usage: scripts/render-example.sh DIR OUT.png [render_example.py options: --warp S,
#        --size WxH (default 1600x700), --point-size PX, --reader T|xdmf2]
#
# Installs Debian's paraview, xvfb, xauth and fonts-dejavu-core (apt-get, as root or
# with sudo) only if they are missing. Debian's ParaView 5.11 cannot render without an
# X server (no EGL or OSMesa; --force-offscreen-rendering segfaults), so it runs under
# xvfb-run.
set -euo pipefail

usage() { echo "usage: $0 DIR OUT.png [--warp S] [--size WxH] [--point-size PX] [--reader T|xdmf2]" >&2; exit 2; }
[ $# -ge 2 ] || usage
dir=$1; out=$2; shift 2
here=$(cd "$(dirname "$0")" && pwd)

[ -d "$dir" ] || { echo "render-example: $dir is not a directory" >&2; exit 1; }
for f in fields.xdmf fields.h5; do
  [ -f "$dir/$f" ] || { echo "render-example: $dir/$f is missing" >&2; exit 1; }
done
outdir=$(dirname "$out")
[ -d "$outdir" ] || { echo "render-example: the directory of $out does not exist" >&2; exit 1; }

need=()
command -v pvpython >/dev/null 2>&1 || need+=(paraview)
command -v xvfb-run >/dev/null 2>&1 || need+=(xvfb)
command -v xauth >/dev/null 2>&1 || need+=(xauth)
# DejaVu Sans: the default font of Debian's ParaView draws "[Pa]" as "(Pa)".
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core)
if [ ${#need[@]} -gt 0 ]; then
  echo "render-example: installing ${need[*]} (Debian packages; paraview alone is about 250 MB and a few minutes)" >&2
  if [ "$(id -u)" -ne 0 ]; then sudo=sudo; else sudo=; fi
  $sudo apt-get update -qq
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
fi

# Absolute paths: ParaView 5.11's Xdmf3 readers abort on a bare file name.
xdmf=$(cd "$dir" && pwd)/fields.xdmf
png=$(cd "$outdir" && pwd)/$(basename "$out")
# A virtual screen larger than the default 1600x700 image.
exec xvfb-run -a -s "-screen 0 1920x1080x24" \
  pvpython --no-mpi "$here/paraview/render_example.py" "$xdmf" "$png" "$@"
