#!/usr/bin/python3
"""Reads lsm snapshots back with VTK's own XML reader (Debian's python3-vtk9), for test_vtk.cpp.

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
import xml.etree.ElementTree as ET

try:
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkOutputWindow, vtkStringOutputWindow
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
except ImportError as e:  # pragma: no cover
    print(f"read_vtu.py: VTK's Python module is missing ({e}); install python3-vtk9",
          file=sys.stderr)
    sys.exit(2)

# Every error and warning of VTK (the reader's and its XML parser's) goes into this string.
messages = vtkStringOutputWindow()
vtkOutputWindow.SetInstance(messages)


def read(path):
    if not os.path.isfile(path):
        print(f"read_vtu.py: no such file {path}", file=sys.stderr)
        sys.exit(2)
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(path)
    reader.Update()
    grid = reader.GetOutput()
    text = messages.GetOutput()
    if text or reader.GetErrorCode() != 0 or grid is None or grid.GetPoints() is None:
        print(f"read_vtu.py: VTK rejected {path}: {text.strip()}", file=sys.stderr)
        sys.exit(2)
    return grid


def values(arr):
    a = vtk_to_numpy(arr).reshape(-1)
    if a.dtype.kind == "f":
        return [float(v).hex() for v in a]
    return [str(int(v)) for v in a]


def line(kind, name, arr, out):
    type_name = arr.GetDataTypeAsString().replace(" ", "_")
    out.append(" ".join([kind, name, type_name, str(arr.GetNumberOfComponents()),
                         str(arr.GetNumberOfTuples())] + values(arr)))
    names = [arr.GetComponentName(c) for c in range(arr.GetNumberOfComponents())]
    if any(names):
        out.append(" ".join(["components", name] + [n or "-" for n in names]))


def dump_vtu(path):
    grid = read(path)
    out = []
    fd = grid.GetFieldData()
    for k in range(fd.GetNumberOfArrays()):
        line("field", fd.GetArrayName(k), fd.GetArray(k), out)
    pd = grid.GetPointData()
    for k in range(pd.GetNumberOfArrays()):
        line("point", pd.GetArrayName(k), pd.GetArray(k), out)
    line("points", "Points", grid.GetPoints().GetData(), out)
    cells = grid.GetCells()
    line("connectivity", "connectivity", cells.GetConnectivityArray(), out)
    line("offsets", "offsets", cells.GetOffsetsArray(), out)
    line("types", "types", grid.GetCellTypesArray(), out)
    print("\n".join(out))


def dump_pvd(path):
    root = ET.parse(path).getroot()
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        print(f"read_vtu.py: {path} is not a VTK collection", file=sys.stderr)
        sys.exit(2)
    base = os.path.dirname(path)
    for ds in root.iter("DataSet"):
        grid = read(os.path.join(base, ds.get("file")))
        time = grid.GetFieldData().GetArray("TimeValue")
        t = float(vtk_to_numpy(time)[0]).hex() if time is not None else "-"
        print("dataset", ds.get("timestep"), ds.get("file"), grid.GetNumberOfPoints(), t)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("vtu", "pvd"):
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    (dump_vtu if sys.argv[1] == "vtu" else dump_pvd)(sys.argv[2])
