#!/usr/bin/python3
"""Reads lsm snapshots back with VTK's own XML reader (Debian's python3-vtk9), for test_vtk.cpp.
The reading itself is python/lsm_plot/vtu.py (the one `lsm plot` uses); this prints it.

  read_vtu.py vtu FILE   every array of an UnstructuredGrid .vtu, one per line:
                         KIND NAME TYPE COMPONENTS TUPLES VALUE...
                         KIND is field, point, points, connectivity, offsets or types; a
                         floating value is printed as float.hex() (exact), an integer in decimal;
                         a named component list follows as: components NAME C0 C1 ...
  read_vtu.py pvd FILE   the .pvd collection, checked by a strict XML parser: one line per data
                         set, "dataset TIMESTEP FILE POINTS TIME", with each listed file opened by
                         the VTK reader (POINTS, and TIME its TimeValue field as float.hex()).

Exits 2 with a message when the reader is missing or rejects a file.
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
from lsm_plot.vtu import SnapshotError, read_collection, read_grid  # noqa: E402


def values(a):
    v = a.values.reshape(-1)
    if v.dtype.kind == "f":
        return [float(x).hex() for x in v]
    return [str(int(x)) for x in v]


def line(kind, a, out):
    out.append(" ".join([kind, a.name, a.type.replace(" ", "_"), str(a.components),
                         str(a.values.shape[0])] + values(a)))
    if a.component_names:
        out.append(" ".join(["components", a.name] + [n or "-" for n in a.component_names]))


def dump_vtu(path):
    grid = read_grid(path)
    out = []
    for a in grid.field.values():
        line("field", a, out)
    for a in grid.point.values():
        line("point", a, out)
    line("points", grid.points, out)
    line("connectivity", grid.connectivity, out)
    line("offsets", grid.offsets, out)
    line("types", grid.types, out)
    print("\n".join(out))


def dump_pvd(path):
    for ds in read_collection(path):
        grid = read_grid(ds.path)
        time = grid.field.get("TimeValue")
        t = float(time.values[0, 0]).hex() if time is not None else "-"
        print("dataset", ds.timestep, ds.file, grid.points.values.shape[0], t)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("vtu", "pvd"):
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    try:
        (dump_vtu if sys.argv[1] == "vtu" else dump_pvd)(sys.argv[2])
    except SnapshotError as e:
        print(f"read_vtu.py: {e}", file=sys.stderr)
        sys.exit(2)
