"""The files of one run folder (docs: README.md, "Running a scenario", its table of a run's files;
/work/shared contract): CSV series by column name, summary.json, and the units they are written in."""
import csv
import json
import os

import numpy as np

# The files a run or an experiment writes; a folder with none of them is not a run folder.
RUN_FILES = ("energy.csv", "contacts.csv", "series.csv", "seismograms.csv", "events.csv",
             "profile.csv", "plates.csv", "summary.json", "particles.pvd", "snapshots")


class PlotError(Exception):
    """A problem with the input: one line, naming the file."""


# Columns of names in lsm's files (plates.csv's plate), kept as text whatever they look like.
TEXT_COLUMNS = frozenset({"plate", "wall", "name", "stage"})


class Table:
    """A CSV file with a header: columns by name, numbers as float arrays, other text as str."""

    def __init__(self, path):
        self.path = path
        self.name = os.path.basename(path)
        try:
            with open(path, newline="") as f:
                rows = list(csv.reader(f))
        except OSError as e:
            raise PlotError(f"cannot read {path}: {e.strerror}")
        except (UnicodeDecodeError, csv.Error) as e:  # binary or mangled: not a table lsm wrote
            raise PlotError(f"{path} is not a CSV table ({e.__class__.__name__}: {e})")
        if not rows:
            raise PlotError(f"{path} is empty (no header)")
        self.columns = [c.strip() for c in rows[0]]
        body = [r for r in rows[1:] if r]
        for k, r in enumerate(body):
            if len(r) != len(self.columns):
                raise PlotError(f"{path} line {k + 2}: {len(r)} values for {len(self.columns)} "
                                "columns")
        self.rows = len(body)
        self._data = {}
        for c, name in enumerate(self.columns):
            text = [r[c] for r in body]
            numbers, bad = [], None
            for k, t in enumerate(text):
                try:
                    numbers.append(float(t))
                except ValueError:
                    bad = k if bad is None else bad
            if name in TEXT_COLUMNS:  # (names, which may look like numbers: a plate named "1")
                self._data[name] = np.array(text, dtype=str)
            elif bad is None:
                self._data[name] = np.array(numbers, dtype=float)
            elif numbers:  # a column of numbers with a cell that is not one
                raise PlotError(f"{path} line {bad + 2}, column '{name}': '{text[bad]}' is not a number")
            else:
                self._data[name] = np.array(text, dtype=str)

    def has(self, *names):
        return all(n in self._data for n in names)

    def __getitem__(self, name):
        if name not in self._data:
            raise PlotError(f"{self.path} has no column '{name}' (columns: "
                            f"{','.join(self.columns)})")
        return self._data[name]

    def require(self, *names):
        for n in names:
            self[n]
        return self


class Run:
    """One run folder: the tables and summary present, and the units of its times and energies."""

    def __init__(self, folder):
        if os.path.exists(folder) and not os.path.isdir(folder):
            raise PlotError(f"run folder '{folder}' is a file, not a folder")
        if not os.path.isdir(folder):
            raise PlotError(f"run folder '{folder}' not found")
        self.folder = folder
        present = [f for f in RUN_FILES if os.path.exists(os.path.join(folder, f))]
        if not present:
            raise PlotError(f"no run files in '{folder}' (expected energy.csv, summary.json, "
                            "snapshots/ ...)")
        self.summary = {}
        path = self.path("summary.json")
        if os.path.isfile(path):
            try:
                with open(path) as f:
                    self.summary = json.load(f)
            except (OSError, ValueError) as e:
                raise PlotError(f"cannot read {path}: {e}")
            if not isinstance(self.summary, dict):
                raise PlotError(f"{path} is not a JSON object")
        self._tables = {}

    def path(self, name):
        return os.path.join(self.folder, name)

    def has(self, name):
        return os.path.isfile(self.path(name))

    def table(self, name):
        """The CSV file `name`, or None when the run has none."""
        if name not in self._tables:
            self._tables[name] = Table(self.path(name)) if self.has(name) else None
        return self._tables[name]

    @property
    def si(self):
        return str(self.summary.get("units", "")).startswith("SI")

    @property
    def time_label(self):
        return "time (s)" if self.si else "time (sqrt(m/k))"

    @property
    def energy_unit(self):
        return "J" if self.si else "k r0²"

    def figure(self, name):
        """A number of summary.json, or None when absent or not a number."""
        v = self.summary.get(name)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None

    @property
    def experiment(self):
        """The experiment type: summary.json's, or else the one whose files are present (a run
        still going or stopped has no summary.json yet)."""
        e = self.summary.get("experiment")
        if isinstance(e, str) and e:
            return e
        return self.experiment_from_files()

    def experiment_from_files(self):
        """The experiment whose files are present ("none" when none is)."""
        if self.has("seismograms.csv"):
            return "waves"
        if self.has("profile.csv"):
            return "gouge"
        if self.has("events.csv"):
            return "stick-slip"
        series = self.table("series.csv")
        if series is not None:
            if series.has("friction"):
                return "stick-slip"
            if series.has("strain_lateral"):
                return "elastic"
            if series.has("stress_axial", "broken_bonds"):
                return "fracture"
        return "none"
