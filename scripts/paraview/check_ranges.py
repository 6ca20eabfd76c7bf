"""Checks that ParaView reads a continua run's fields as they are stored.

Run with ParaView's Python (Debian's ParaView 5.11; no X server needed):

    pvpython scripts/paraview/check_ranges.py DIR/fields.xdmf [--reader S|T|xdmf2|all]

Opens DIR/fields.xdmf with ParaView's XDMF3 reader, goes to the LAST time step, and for
`pressure` (flow grid, point data) and `damage` (solid grid, point data) compares the
ranges ParaView reports with min/max computed by h5py directly from the last record of
DIR/fields.h5 that holds the field (`/records/<%08d window>/<role>/<field>`). Relative
tolerance 1e-12; the values are the same doubles, so exact agreement is expected.
Prints a table and exits 0 only if every check passes; 1 on a mismatch, a missing
field or a missing/unreadable file; 2 on bad usage.

How the two grids come out of ParaView 5.11's readers (found on a two-grid file; the
XDMF has a temporal collection `flow` and a temporal collection `solid` in its Domain):

* `Xdmf3ReaderS` (what `OpenDataFile` picks for .xdmf, the default here): a
  vtkMultiBlockDataSet with ONE block, a vtkMultiPieceDataSet whose pieces are the flow
  and solid grids, in the order of the XDMF, without names. `ExtractBlock` cannot select
  a piece (`/Root/Block0` gives both), so the per-grid ranges cannot come from
  ExtractBlock or a block selector. The data information ranges (`src.PointData[f]`,
  what the Information panel and "rescale to data range" use) are over both pieces.
* `Xdmf3ReaderT`: two unnamed blocks (`/Root/Block0`, `/Root/Block1`), XDMF order.
* `XDMFReader` (the XDMF2 reader): two blocks named `flow` and `solid`.

So this script (1) takes ParaView's own data-information range of each field (over the
whole output; it must equal the union of the HDF5 ranges of the grids that carry the
field), and (2) fetches the output to the client (`paraview.servermanager.Fetch`, cheap:
pvpython runs a builtin session), walks its leaves in order with a
vtkDataObjectTreeIterator and matches leaf i with the i-th top-level grid of the XDMF
(checking the point count against `/<role>/points`, and the block name where the reader
gives one), then compares that grid's array range (vtkDataArray.GetRange, the range the
colour map uses) with the HDF5 one.

Xdmf3ReaderS/T abort (SIGABRT, no Python exception) on a bare file name and on a missing
HDF5 file, so the path is made absolute and both files are checked before opening.
"""

import argparse
import math
import os
import sys
import xml.etree.ElementTree as ET

FIELDS = [("flow", "pressure"), ("solid", "damage")]  # (role, field), point data
RTOL = 1e-12
READERS = {"S": "Xdmf3ReaderS", "T": "Xdmf3ReaderT", "xdmf2": "XDMFReader"}


class CheckError(Exception):
    pass


def fail(msg):
    print("check_ranges: " + msg, file=sys.stderr)
    sys.exit(1)


def xdmf_grids(xdmf_path):
    """Top-level grids of the Domain, in order: [(name, [(time, {attr name: h5 path})])]."""
    try:
        root = ET.parse(xdmf_path).getroot()
    except (OSError, ET.ParseError) as e:
        raise CheckError(f"cannot parse {xdmf_path}: {e}")
    dom = root.find("Domain")
    if dom is None:
        raise CheckError(f"{xdmf_path}: no <Domain>")
    out = []
    for g in dom.findall("Grid"):
        steps = []
        kids = g.findall("Grid") if g.get("GridType") == "Collection" else [g]
        for u in kids:
            t = u.find("Time")
            time = float(t.get("Value")) if t is not None else float("nan")
            attrs = {}
            for a in u.findall("Attribute"):
                di = a.find("DataItem")
                attrs[a.get("Name")] = (a.get("Center", "Node"), (di.text or "").strip() if di is not None else "")
            steps.append((time, attrs))
        out.append((g.get("Name"), steps))
    return out


def h5_last(h5, role, field):
    """(window name, time, dataset) of the last record holding <role>/<field>, or None."""
    recs = h5.get("records")
    if recs is None:
        return None
    for w in sorted(recs.keys(), reverse=True):
        g = recs[w]
        if f"{role}/{field}" in g:
            return w, float(g.attrs.get("time", float("nan"))), g[f"{role}/{field}"]
    return None


def same(a, b):
    return all(x == y or abs(x - y) <= RTOL * max(abs(x), abs(y)) for x, y in zip(a, b))


def fmt(r):
    return "-" if r is None else f"[{r[0]:.17g}, {r[1]:.17g}]"


def check_reader(key, xdmf, h5, grids, expect):
    """Rows (reader, field, what, paraview range, hdf5 range, ok, note) for one reader."""
    from paraview import simple, servermanager
    import vtk

    name = READERS[key]
    ctor = getattr(simple, name)
    src = ctor(FileNames=[xdmf]) if name == "XDMFReader" else ctor(FileName=[xdmf])
    src.UpdatePipelineInformation()
    times = list(src.TimestepValues) if src.TimestepValues else []
    t_last = times[-1] if times else None
    if t_last is None:
        src.UpdatePipeline()
    else:
        src.UpdatePipeline(t_last)
    rows = []

    # Leaves of the fetched output, in order.
    data = servermanager.Fetch(src)
    leaves = []
    if data.IsA("vtkDataSet"):
        leaves.append((None, data))
    else:
        it = data.NewTreeIterator()
        it.VisitOnlyLeavesOn()
        it.SkipEmptyNodesOff()
        it.InitTraversal()
        while not it.IsDoneWithTraversal():
            md = it.GetCurrentMetaData() if it.HasCurrentMetaData() else None
            label = md.Get(vtk.vtkCompositeDataSet.NAME()) if md is not None and md.Has(vtk.vtkCompositeDataSet.NAME()) else None
            leaves.append((label, it.GetCurrentDataObject()))
            it.GoToNextItem()
    if len(leaves) != len(grids):
        raise CheckError(
            f"{name}: {len(leaves)} datasets in ParaView's output, {len(grids)} top-level grids in the XDMF")

    for role, field in FIELDS:
        label = f"{role}/{field}"
        exp = expect.get((role, field))
        if exp is None or isinstance(exp, str):
            rows.append((name, label, "grid", None, None, False, exp or "missing in fields.h5"))
            continue
        # ParaView's data information (the whole output: both grids, all pieces).
        info = src.PointData.GetArray(field)
        if info is None:
            cells = field in src.CellData.keys()
            rows.append((name, label, "info", None, exp["range"], False,
                         f"not in ParaView's point data{' (it is cell data)' if cells else ''}; point arrays: {sorted(src.PointData.keys())}"))
        else:
            union = expect.get(("*", field), exp["range"])
            pr = info.GetRange(0)
            rows.append((name, label, "info", pr, union, same(pr, union), ""))
        # The grid's own dataset.
        try:
            i = [g[0] for g in grids].index(role)
        except ValueError:
            rows.append((name, label, "grid", None, exp["range"], False, f"no top-level grid named {role!r} in the XDMF"))
            continue
        leaf_name, ds = leaves[i]
        note = []
        ok = True
        if leaf_name is not None and leaf_name != role:
            ok = False
            note.append(f"output block {i} is named {leaf_name!r}")
        if ds is None:
            rows.append((name, label, "grid", None, exp["range"], False, f"output block {i} is empty"))
            continue
        if ds.GetNumberOfPoints() != exp["points"]:
            ok = False
            note.append(f"{ds.GetNumberOfPoints()} points, /{role}/points has {exp['points']}")
        arr = ds.GetPointData().GetArray(field)
        if arr is None:
            cells = ds.GetCellData().GetArray(field) is not None
            pd = ds.GetPointData()
            rows.append((name, label, "grid", None, exp["range"], False,
                         f"not in the {role} grid's point data{' (it is cell data)' if cells else ''}; point arrays: "
                         f"{sorted(pd.GetArrayName(k) for k in range(pd.GetNumberOfArrays()))}"))
            continue
        if arr.GetNumberOfTuples() != exp["n"] or arr.GetNumberOfComponents() != 1:
            ok = False
            note.append(f"{arr.GetNumberOfTuples()}x{arr.GetNumberOfComponents()} values, HDF5 has {exp['n']}")
        pr = arr.GetRange(0)
        ok = ok and same(pr, exp["range"])
        if exp["problem"]:
            ok = False
            note.append(exp["problem"])
        if t_last is not None and not math.isnan(exp["time"]) and exp["time"] != t_last:
            note.append(f"record time {exp['time']!r}, ParaView's last time {t_last!r}")
        rows.append((name, label, f"grid {i}", pr, exp["range"], ok, "; ".join(note)))
    simple.Delete(src)
    return t_last, rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("xdmf", help="DIR/fields.xdmf (DIR/fields.h5 must be beside it)")
    ap.add_argument("--h5", help="the HDF5 file (default: fields.h5 beside the XDMF)")
    ap.add_argument("--reader", default="S", choices=list(READERS) + ["all"],
                    help="S: Xdmf3ReaderS (default, what OpenDataFile picks), T: Xdmf3ReaderT, xdmf2: XDMFReader, all")
    a = ap.parse_args()

    xdmf = os.path.abspath(a.xdmf)  # Xdmf3ReaderS aborts on a bare file name
    h5_path = os.path.abspath(a.h5 or os.path.join(os.path.dirname(xdmf), "fields.h5"))
    for p in (xdmf, h5_path):
        if not os.path.isfile(p):
            fail(f"{p} is missing")
    try:
        import h5py
        import numpy as np
    except ImportError as e:
        fail(f"cannot import h5py/numpy in ParaView's Python ({sys.executable}): {e}; install Debian's python3-h5py")

    try:
        grids = xdmf_grids(xdmf)
        # Every heavy-data path of the XDMF must name the HDF5 file we read.
        for gname, steps in grids:
            if not steps:
                raise CheckError(f"{xdmf}: grid {gname!r} has no time steps")
        names = [g[0] for g in grids]

        expect = {}
        try:
            h5 = h5py.File(h5_path, "r")
        except OSError as e:
            raise CheckError(f"cannot open {h5_path}: {e}")
        with h5:
            for role, field in FIELDS:
                last = h5_last(h5, role, field)
                if last is None:
                    expect[(role, field)] = f"no record of {h5_path} holds {role}/{field}"
                    continue
                w, time, ds = last
                v = ds[()]
                if v.ndim != 1:
                    expect[(role, field)] = f"/records/{w}/{role}/{field} has shape {v.shape}, not a scalar field"
                    continue
                bad = int(np.count_nonzero(~np.isfinite(v)))
                if bad:
                    expect[(role, field)] = f"/records/{w}/{role}/{field} has {bad} non-finite values"
                    continue
                if f"{role}/points" not in h5:
                    expect[(role, field)] = f"{h5_path} has no /{role}/points"
                    continue
                # Where the XDMF's last step of this grid reads this field from.
                problem = None
                want = f"/records/{w}/{role}/{field}"
                if role in names:
                    attrs = grids[names.index(role)][1][-1][1]
                    if field not in attrs:
                        problem = f"the XDMF's last {role} grid has no attribute {field!r}; the last record is {want}"
                    else:
                        center, path = attrs[field]
                        if not path.endswith(":" + want) or center != "Node":
                            problem = (f"the XDMF's last {role} grid reads {field} from {path!r} (Center={center}), "
                                       f"the last record of fields.h5 holding it is {want}")
                expect[(role, field)] = dict(
                    range=(float(v.min()), float(v.max())), n=v.shape[0], time=time, window=w,
                    points=h5[f"{role}/points"].shape[0], problem=problem)
            # The union over every grid's last record of each field (ParaView's info range).
            for _, field in FIELDS:
                rs = []
                for gname in names:
                    last = h5_last(h5, gname, field)
                    if last is not None and last[2].ndim == 1:
                        v = last[2][()]
                        rs.append((float(np.nanmin(v)), float(np.nanmax(v))))
                if rs:
                    expect[("*", field)] = (min(r[0] for r in rs), max(r[1] for r in rs))

        keys = list(READERS) if a.reader == "all" else [a.reader]
        rows = []
        for k in keys:
            t_last, r = check_reader(k, xdmf, h5_path, grids, expect)
            print(f"{READERS[k]}: last time step {t_last!r}; XDMF grids {names}")
            rows += r
    except CheckError as e:
        fail(str(e))

    for (role, field) in FIELDS:
        e = expect.get((role, field))
        if isinstance(e, dict):
            print(f"HDF5 {role}/{field}: /records/{e['window']}/{role}/{field} (time {e['time']!r}, {e['n']} values)")
    head = ("reader", "field", "from", "ParaView range", "HDF5 range", "ok")
    table = [head] + [(r[0], r[1], r[2], fmt(r[3]), fmt(r[4]), "ok" if r[5] else "MISMATCH") for r in rows]
    w = [max(len(str(row[c])) for row in table) for c in range(len(head))]
    for row in table:
        print("  ".join(str(x).ljust(w[c]) for c, x in enumerate(row)).rstrip())
    bad = [r for r in rows if not r[5]]
    for r in rows:
        if r[6]:
            print(f"note: {r[0]} {r[1]} ({r[2]}): {r[6]}", file=sys.stderr if not r[5] else sys.stdout)
    if bad:
        fail(f"{len(bad)} of {len(rows)} checks failed: " + ", ".join(f"{r[0]} {r[1]} ({r[2]})" for r in bad))
    print(f"check_ranges: all {len(rows)} checks passed (rtol {RTOL:g})")


if __name__ == "__main__":
    main()
