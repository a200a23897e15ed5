"""lsm's particle snapshots (.vtu) and their collection (.pvd), read by VTK's own XML reader
(Debian's python3-vtk9), so what is plotted is what ParaView sees."""
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np


class SnapshotError(Exception):
    """A snapshot that cannot be read: the message names the file."""


@dataclass
class Array:
    name: str
    type: str                # VTK's name of the value type, e.g. "double", "long long"
    components: int
    values: np.ndarray       # tuples x components
    component_names: list = field(default_factory=list)  # empty when none is named


@dataclass
class Grid:
    path: str
    field: dict              # name -> Array (FieldData)
    point: dict              # name -> Array (PointData)
    points: Array
    connectivity: Array
    offsets: Array
    types: Array

    @property
    def time(self):
        a = self.field.get("TimeValue")
        return float(a.values[0, 0]) if a is not None else float("nan")

    @property
    def step(self):
        a = self.field.get("step")
        return int(a.values[0, 0]) if a is not None else -1

    def scalar(self, name):
        """One value per particle (the first component of PointData `name`)."""
        if name not in self.point:
            raise SnapshotError(f"{self.path} has no point array '{name}'")
        return self.point[name].values[:, 0]


@dataclass
class DataSet:
    timestep: str            # as written in the .pvd
    file: str                # relative to the .pvd
    path: str


_vtk = None


def _reader_module():
    """VTK's modules, imported once and only when a snapshot is read (the CSV figures need none);
    every VTK error and warning is collected in one string instead of the terminal."""
    global _vtk
    if _vtk is None:
        try:
            from vtkmodules.util.numpy_support import vtk_to_numpy
            from vtkmodules.vtkCommonCore import vtkOutputWindow, vtkStringOutputWindow
            from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
        except ImportError as e:
            raise SnapshotError(f"VTK's Python module is missing ({e}); install python3-vtk9")
        messages = vtkStringOutputWindow()
        vtkOutputWindow.SetInstance(messages)
        try:  # VTK's logger writes its own lines (coloured) to stderr besides the output window
            from vtkmodules.vtkCommonCore import vtkLogger
            vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
        except ImportError:
            pass
        _vtk = (vtk_to_numpy, vtkXMLUnstructuredGridReader, messages)
    return _vtk


def _array(vtk_to_numpy, arr, name):
    c = arr.GetNumberOfComponents()
    values = np.array(vtk_to_numpy(arr)).reshape(arr.GetNumberOfTuples(), c)
    names = [arr.GetComponentName(k) for k in range(c)]
    return Array(name=name, type=arr.GetDataTypeAsString(), components=c, values=values,
                 component_names=[n or "" for n in names] if any(names) else [])


def read_grid(path):
    """Every array of one UnstructuredGrid .vtu; SnapshotError if VTK rejects it."""
    vtk_to_numpy, Reader, messages = _reader_module()
    if not os.path.isfile(path):
        raise SnapshotError(f"no such file {path}")
    seen = len(messages.GetOutput())  # what earlier files left
    reader = Reader()
    reader.SetFileName(path)
    reader.Update()
    grid = reader.GetOutput()
    text = messages.GetOutput()[seen:]
    if text or reader.GetErrorCode() != 0 or grid is None or grid.GetPoints() is None:
        raise SnapshotError(f"VTK rejected {path}: {' '.join(text.split())}")
    fd, pd = grid.GetFieldData(), grid.GetPointData()
    cells = grid.GetCells()
    return Grid(
        path=path,
        field={fd.GetArrayName(k): _array(vtk_to_numpy, fd.GetArray(k), fd.GetArrayName(k))
               for k in range(fd.GetNumberOfArrays())},
        point={pd.GetArrayName(k): _array(vtk_to_numpy, pd.GetArray(k), pd.GetArrayName(k))
               for k in range(pd.GetNumberOfArrays())},
        points=_array(vtk_to_numpy, grid.GetPoints().GetData(), "Points"),
        connectivity=_array(vtk_to_numpy, cells.GetConnectivityArray(), "connectivity"),
        offsets=_array(vtk_to_numpy, cells.GetOffsetsArray(), "offsets"),
        types=_array(vtk_to_numpy, grid.GetCellTypesArray(), "types"))


def read_collection(path):
    """The data sets of a .pvd in its order, checked by a strict XML parser."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise SnapshotError(f"cannot read {path}: {e}")
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise SnapshotError(f"{path} is not a VTK collection")
    base = os.path.dirname(path)
    return [DataSet(ds.get("timestep"), ds.get("file"), os.path.join(base, ds.get("file")))
            for ds in root.iter("DataSet")]


def snapshot_files(run_dir):
    """The run's snapshots in time order: those of particles.pvd, or else snapshots/*.vtu by name
    (particles_<step>.vtu, the step zero-padded, so name order is step order)."""
    pvd = os.path.join(run_dir, "particles.pvd")
    if os.path.isfile(pvd):
        return [d.path for d in read_collection(pvd)]
    folder = os.path.join(run_dir, "snapshots")
    if not os.path.isdir(folder):
        return []
    return [os.path.join(folder, f) for f in sorted(os.listdir(folder)) if f.endswith(".vtu")]
