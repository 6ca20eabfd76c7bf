"""Renders one picture of the last time step of a continua run (ParaView 5.11 pvpython).

    xvfb-run -a -s "-screen 0 1920x1080x24" pvpython scripts/paraview/render_example.py \
        DIR/fields.xdmf OUT.png [--warp S] [--size 1600x700] [--isobars N]
        [--point-size PX] [--reader T|xdmf2]

Left view: the solid's particles coloured by damage, moved by the displacement vector
(Warp By Vector; the scale factor is chosen so the largest displacement is about 4 % of
the particle cloud's size, rounded to 1, 2 or 5 x 10^k, unless --warp is given; the
annotation states it). Right view: the flow mesh coloured by pressure (surface), with
white isobars (Contour; 9 by default) that show where the crack bends the field. One
layout, two render views side by side, saved with SaveScreenshot.

Notes on ParaView 5.11 (Debian build), found while writing this:
* Rendering needs an X server: the Debian build has no EGL/OSMesa, and
  --force-offscreen-rendering segfaults in vtkSMViewProxy::StillRender. Run under
  xvfb-run (scripts/render-example.sh does).
* Xdmf3ReaderS (OpenDataFile's pick) puts the flow and solid grids in ONE multipiece
  block, which ExtractBlock cannot split, so one cannot colour the two grids
  separately. Xdmf3ReaderT gives one (unnamed) block per top-level grid, selectable as
  `/Root/Block<i>` with i the grid's place in the XDMF; that is what this script uses
  (the XDMF2 reader, --reader xdmf2, names them `/Root/flow`, `/Root/solid`).
* Absolute file names only: Xdmf3Reader* abort on a bare file name.
* The default font draws "[" "]" as "(" ")"; titles use DejaVu Sans from its file.
* Two render views in one layout (SplitHorizontal) and SaveScreenshot(layout,
  SaveAllViews=1) work under Xvfb; Xdmf3ReaderT and XDMFReader give identical pixels.
"""

import argparse
import math
import os
import sys
import xml.etree.ElementTree as ET

from paraview.simple import (
    AssignViewToLayout, ColorBy, Contour, CreateLayout, CreateView, ExtractBlock, GetAnimationScene,
    GetColorTransferFunction, GetOpacityTransferFunction, GetScalarBar, MergeBlocks,
    SaveScreenshot, Show, Text, WarpByVector, Xdmf3ReaderT, XDMFReader,
)


def die(msg):
    print("render_example: " + msg, file=sys.stderr)
    sys.exit(1)


def nice(x):
    """The 1, 2 or 5 x 10^k nearest to x (in ratio)."""
    if not (x > 0 and math.isfinite(x)):
        return 1.0
    e = math.floor(math.log10(x))
    cands = [m * 10.0 ** k for k in (e - 1, e, e + 1) for m in (1, 2, 5)]
    return min(cands, key=lambda c: abs(math.log(c / x)))


def grid_names(xdmf):
    dom = ET.parse(xdmf).getroot().find("Domain")
    return [g.get("Name") for g in dom.findall("Grid")] if dom is not None else []


# Debian's ParaView 5.11 default font ("Arial", mapped to a bundled font) draws "[" and "]"
# as "(" and ")", so "pressure [Pa]" would read "pressure (Pa)": use DejaVu Sans from a file.
FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"


def font(obj, *prefixes):
    if not os.path.isfile(FONT):
        return
    for p in prefixes:
        setattr(obj, p + "FontFamily", "File")
        setattr(obj, p + "FontFile", FONT)


def style_bar(bar, title):
    bar.Title = title
    font(bar, "Title", "Label")
    bar.ComponentTitle = ""
    bar.TitleColor = [0, 0, 0]
    bar.LabelColor = [0, 0, 0]
    bar.TitleFontSize = 18
    bar.LabelFontSize = 15
    bar.ScalarBarLength = 0.5
    bar.WindowLocation = "Any Location"
    bar.Orientation = "Vertical"
    bar.Position = [0.80, 0.2]
    bar.AutomaticLabelFormat = 0
    bar.LabelFormat = "%-.3g"
    bar.RangeLabelFormat = "%-.4g"
    bar.AddRangeLabels = 1
    bar.DrawTickLabels = 1
    bar.Visibility = 1


def new_view(w, h):
    v = CreateView("RenderView")
    v.ViewSize = [w, h]
    v.OrientationAxesVisibility = 0
    # 5.11: the background follows the colour palette unless this is switched off.
    if hasattr(v, "UseColorPaletteForBackground"):
        v.UseColorPaletteForBackground = 0
    v.Background = [1, 1, 1]
    return v


def annotate(view, text, pos, size=16):
    t = Text(Text=text)
    d = Show(t, view)
    d.Color = [0, 0, 0]
    d.FontSize = size
    d.WindowLocation = pos
    d.Justification = "Left"
    font(d, "")
    return t


def camera(view, bounds):
    """Looks at bounds (xmin, xmax, ymin, ymax, zmin, zmax): down -z for flat data."""
    cx, cy, cz = [(bounds[2 * i] + bounds[2 * i + 1]) / 2 for i in range(3)]
    dx, dy, dz = [bounds[2 * i + 1] - bounds[2 * i] for i in range(3)]
    big = max(dx, dy, dz, 1e-30)
    view.CameraFocalPoint = [cx, cy, cz]
    if dz <= 1e-9 * big:  # 2-D data in the xy plane
        view.InteractionMode = "2D"
        view.CameraViewUp = [0, 1, 0]
        view.CameraParallelProjection = 1
        # Fit the box into the part of the view the texts (top) and the scalar bar
        # (right) leave free: x in [0.03, 0.77], y in [0.04, 0.86] of the view.
        w, h = view.ViewSize
        aspect = w / h
        x0, x1, y0, y1 = 0.03, 0.77, 0.04, 0.86
        scale = max(dy / (2 * (y1 - y0)), dx / (2 * (x1 - x0) * aspect), 1e-30)
        view.CameraParallelScale = scale
        fx = cx + (0.5 - (x0 + x1) / 2) * 2 * scale * aspect
        fy = cy + (0.5 - (y0 + y1) / 2) * 2 * scale
        view.CameraFocalPoint = [fx, fy, cz]
        view.CameraPosition = [fx, fy, cz + 10 * big]
    else:
        view.CameraPosition = [cx + 1.2 * big, cy - 1.6 * big, cz + 1.0 * big]
        view.CameraViewUp = [0, 0, 1]
        view.ResetCamera()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("xdmf")
    ap.add_argument("png")
    ap.add_argument("--warp", type=float, help="Warp By Vector scale factor (default: automatic)")
    ap.add_argument("--size", default="1600x700", help="image size WxH (default 1600x700)")
    ap.add_argument("--reader", default="T", choices=["T", "xdmf2"],
                    help="T: Xdmf3ReaderT (default), xdmf2: XDMFReader")
    ap.add_argument("--isobars", type=int, default=9,
                    help="pressure isolines drawn on the flow mesh (default 9, 0: none)")
    ap.add_argument("--point-size", type=float, default=0.0,
                    help="particle size in pixels (default: from the particle spacing, at least 3)")
    a = ap.parse_args()
    W, H = (int(x) for x in a.size.lower().split("x"))
    xdmf = os.path.abspath(a.xdmf)  # Xdmf3ReaderT aborts on a bare file name
    png = os.path.abspath(a.png)
    if not os.path.isfile(xdmf):
        die(f"{xdmf} is missing")
    names = grid_names(xdmf)
    for role in ("flow", "solid"):
        if role not in names:
            die(f"{xdmf} has no top-level grid named {role!r} (grids: {names})")

    if a.reader == "xdmf2":
        src = XDMFReader(FileNames=[xdmf])
        sel = {r: f"/Root/{r}" for r in ("flow", "solid")}
    else:
        src = Xdmf3ReaderT(FileName=[xdmf])
        sel = {r: f"/Root/Block{names.index(r)}" for r in ("flow", "solid")}
    src.UpdatePipelineInformation()
    times = list(src.TimestepValues or [])
    t = times[-1] if times else 0.0
    scene = GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    scene.AnimationTime = t

    # MergeBlocks: plain unstructured grids (one dataset each) for the warp and the bounds.
    flow = MergeBlocks(Input=ExtractBlock(Input=src, Selectors=[sel["flow"]]))
    solid = MergeBlocks(Input=ExtractBlock(Input=src, Selectors=[sel["solid"]]))
    flow.UpdatePipeline(t)
    solid.UpdatePipeline(t)
    for name, s, arr in (("flow", flow, "pressure"), ("solid", solid, "damage")):
        if s.GetDataInformation().GetNumberOfPoints() == 0:
            die(f"the {name} grid is empty at t = {t!r} (selector {sel[name]})")
        if arr not in s.PointData.keys():
            die(f"the {name} grid has no point array {arr!r} (point arrays: {s.PointData.keys()})")
    if "displacement" not in solid.PointData.keys():
        die(f"the solid grid has no point array 'displacement' (point arrays: {solid.PointData.keys()})")

    sb = solid.GetDataInformation().GetBounds()
    n = solid.GetDataInformation().GetNumberOfPoints()
    ext = [sb[1] - sb[0], sb[3] - sb[2], sb[5] - sb[4]]
    size = max(ext)
    umax = solid.PointData["displacement"].GetRange(-1)[1]  # largest |u|
    if a.warp is not None:
        scale = a.warp
    elif umax > 0:
        scale = nice(0.04 * size / umax)
    else:
        scale = 1.0
    warped = WarpByVector(Input=solid, Vectors=["POINTS", "displacement"], ScaleFactor=scale)
    warped.UpdatePipeline(t)

    # Layout: two views side by side.
    layout = CreateLayout("continua")
    left = new_view(W // 2, H)
    AssignViewToLayout(view=left, layout=layout, hint=0)
    layout.SplitHorizontal(0, 0.5)
    right = new_view(W - W // 2, H)
    AssignViewToLayout(view=right, layout=layout, hint=2)
    for v in (left, right):
        v.ViewTime = t

    # Solid: particles as points, coloured by damage (fixed range [0, 1]).
    sd = Show(warped, left)
    sd.SetRepresentationType("Points")
    flat = [e for e in ext if e > 1e-9 * size]
    spacing = (math.prod(flat) / max(n, 1)) ** (1.0 / max(len(flat), 1)) if flat else size
    # Pixel size of one spacing in the left view (parallel scale = half the view height).
    px = spacing / (size / (0.78 * min(W // 2, H))) if size > 0 else 3
    sd.PointSize = a.point_size or max(3.0, min(8.0, round(px)))
    sd.RenderPointsAsSpheres = 0
    ColorBy(sd, ("POINTS", "damage"))
    dlut = GetColorTransferFunction("damage")
    # Blue (intact) to red (broken); "Turbo" is in 5.11's presets, "Jet" the fallback.
    if not dlut.ApplyPreset("Turbo", True):
        dlut.ApplyPreset("Jet", True)
    dlut.RescaleTransferFunction(0.0, 1.0)
    dlut.AutomaticRescaleRangeMode = "Never"
    GetOpacityTransferFunction("damage").RescaleTransferFunction(0.0, 1.0)
    style_bar(GetScalarBar(dlut, left), "damage [-]")
    sd.SetScalarBarVisibility(left, True)

    # Flow: the mesh surface coloured by pressure (range of the last step).
    fd = Show(flow, right)
    fd.SetRepresentationType("Surface")
    ColorBy(fd, ("POINTS", "pressure"))
    plut = GetColorTransferFunction("pressure")
    plut.ApplyPreset("Viridis (matplotlib)", True)
    pr = flow.PointData["pressure"].GetRange()
    if pr[1] <= pr[0]:
        pr = (pr[0] - 0.5, pr[0] + 0.5)
    plut.RescaleTransferFunction(pr[0], pr[1])
    plut.AutomaticRescaleRangeMode = "Never"
    GetOpacityTransferFunction("pressure").RescaleTransferFunction(pr[0], pr[1])
    style_bar(GetScalarBar(plut, right), "pressure [Pa]")
    fd.SetScalarBarVisibility(right, True)
    # Isobars every tenth of the range: they show where the crack bends the field.
    if a.isobars > 0 and pr[1] > pr[0]:
        levels = [pr[0] + (pr[1] - pr[0]) * k / (a.isobars + 1) for k in range(1, a.isobars + 1)]
        iso = Contour(Input=flow, ContourBy=["POINTS", "pressure"], Isosurfaces=levels)
        iso.UpdatePipeline(t)
        idisp = Show(iso, right)
        ColorBy(idisp, None)
        idisp.AmbientColor = idisp.DiffuseColor = [1, 1, 1]
        idisp.LineWidth = 1.5
        idisp.Opacity = 0.8

    tt = f"t = {t:.6g} s"
    annotate(left, f"solid: {n} particles, coloured by damage\n"
                   f"displaced by displacement x {scale:g} (Warp By Vector)  {tt}", "Upper Left Corner")
    nf = flow.GetDataInformation().GetNumberOfCells()
    iso_txt = f", white isobars every {(pr[1] - pr[0]) / (a.isobars + 1):.3g} Pa" if a.isobars > 0 else ""
    annotate(right, f"flow: mesh ({nf} cells), coloured by pressure{iso_txt}\n{tt}", "Upper Left Corner")

    camera(left, warped.GetDataInformation().GetBounds())
    camera(right, flow.GetDataInformation().GetBounds())
    for v in (left, right):
        v.StillRender()
    SaveScreenshot(png, layout, SaveAllViews=1, ImageResolution=[W, H],
                   OverrideColorPalette="WhiteBackground", TransparentBackground=0)
    if not os.path.isfile(png):
        die(f"SaveScreenshot did not write {png}")
    print(f"render_example: wrote {png} ({W}x{H}), t = {t!r}, warp scale {scale:g}, "
          f"max |u| = {umax:.6g} m, particles {n}, point size {sd.PointSize:g}, "
          f"pressure [{pr[0]:.6g}, {pr[1]:.6g}] Pa")


if __name__ == "__main__":
    main()
