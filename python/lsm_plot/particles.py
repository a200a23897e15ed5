"""Pictures of the particles of chosen snapshots, coloured by broken bonds, speed or heat, and an
animation of the whole series. One colour scale per quantity across all pictures and frames, so
they compare."""
import os

import numpy as np
from matplotlib import animation, colormaps
from matplotlib.collections import EllipseCollection
from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize

from .figures import DPI, figures_dir, new_figure, save
from .run_files import PlotError
from .vtu import SnapshotError, read_grid, snapshot_files

COLOURS = ("broken_bonds", "speed", "heat")
LABELS = {"broken_bonds": "broken bonds of the particle", "speed": "speed |v|",
          "heat": "frictional heat made at the particle"}


def quantity(grid, colour):
    if colour == "speed":
        v = grid.point.get("velocity")
        if v is None:
            raise SnapshotError(f"{grid.path} has no point array 'velocity'")
        return np.hypot(v.values[:, 0], v.values[:, 1])
    return grid.scalar(colour).astype(float)


class Frame:
    """What a picture needs of one snapshot: centres, radii, the colour values, step and time."""

    def __init__(self, path, colours):
        grid = read_grid(path)
        self.path, self.step, self.time = path, grid.step, grid.time
        self.xy = grid.points.values[:, :2].copy()
        self.radius = grid.scalar("radius").astype(float)
        self.values = {c: quantity(grid, c) for c in colours}


def choose(spec, count):
    """Indices into the series for --snapshots: first, last, all, or integers (negative from the
    end), comma-separated; each chosen once, in series order."""
    chosen = []
    for word in (w.strip() for w in spec.split(",")):
        if word == "all":
            chosen.extend(range(count))
        elif word == "first":
            chosen.append(0)
        elif word == "last":
            chosen.append(count - 1)
        else:
            try:
                k = int(word)
            except ValueError:
                raise PlotError(f"--snapshots: '{word}' is not first, last, all or an index")
            if not -count <= k < count:
                raise PlotError(f"--snapshots: index {k} is outside the {count} snapshots")
            chosen.append(k % count)
    return sorted(set(chosen))


def norm_for(colour, frames):
    top = max((float(np.max(f.values[colour])) if f.values[colour].size else 0.0) for f in frames)
    if colour == "broken_bonds":  # integers: one colour per count
        top = max(int(round(top)), 1)
        # intact particles grey, then pale to dark red with the count: the cracks stand out
        shades = colormaps["YlOrRd"](np.linspace(0.25, 1.0, top))
        cmap = ListedColormap(np.vstack([[0.82, 0.82, 0.82, 1.0], shades]))
        return cmap, BoundaryNorm(np.arange(-0.5, top + 1.0), cmap.N)
    cmap = colormaps["viridis" if colour == "speed" else "inferno"]
    return cmap, Normalize(0.0, top if top > 0 else 1.0)


def extent(frames):
    lo = np.min([np.min(f.xy - f.radius[:, None], axis=0) for f in frames], axis=0)
    hi = np.max([np.max(f.xy + f.radius[:, None], axis=0) for f in frames], axis=0)
    pad = 0.02 * np.max(hi - lo)
    return lo - pad, hi + pad


def figure_size(lo, hi):
    w, h = hi - lo
    aspect = h / w if w > 0 else 1.0
    return (8.0, float(np.clip(8.0 * aspect * 0.85 + 1.2, 2.5, 9.0)))


def discs_of(frame, colour, cmap, norm, a):
    discs = EllipseCollection(2 * frame.radius, 2 * frame.radius, np.zeros_like(frame.radius),
                              units="xy", offsets=frame.xy, offset_transform=a.transData,
                              cmap=cmap, norm=norm, linewidths=0)
    discs.set_array(frame.values[colour])
    a.add_collection(discs)
    return discs


def title_of(frame, colour):
    return f"{LABELS[colour]}: step {frame.step}, time {frame.time:.5g}"


def draw(frame, colour, cmap, norm, lo, hi):
    fig, ax = new_figure(1, 1, size=figure_size(lo, hi))
    a = ax[0, 0]
    discs = discs_of(frame, colour, cmap, norm, a)
    a.set_xlim(lo[0], hi[0])
    a.set_ylim(lo[1], hi[1])
    a.set_aspect("equal")
    a.set_xlabel("x (r0)")
    a.set_ylabel("y (r0)")
    a.set_title(title_of(frame, colour))
    bar = fig.colorbar(discs, ax=a, shrink=0.9)
    if colour == "broken_bonds":
        bar.set_ticks(np.arange(0, norm.boundaries[-1]))
    return fig, a, discs


def pictures(run, written, colours, files):
    """The chosen snapshot files (choose() picks them from snapshot_files), one picture each per
    colour."""
    if not files:
        return
    frames = [Frame(f, colours) for f in files]
    lo, hi = extent(frames)
    for colour in colours:
        cmap, norm = norm_for(colour, frames)
        for f in frames:
            fig, _, _ = draw(f, colour, cmap, norm, lo, hi)
            save(fig, run, f"particles_{f.step:09d}_{colour}", written)


def movie(run, written, colour, fmt, max_frames):
    """The snapshot series as an animation: MP4 through ffmpeg, or GIF through Pillow (no new
    dependency); `fmt` auto takes MP4 when ffmpeg is installed."""
    files = snapshot_files(run.folder)
    if not files:
        raise PlotError(f"--movie: no snapshots in '{run.folder}' (set output.snapshot_interval)")
    if len(files) > max_frames:  # evenly spaced, first and last kept
        files = [files[k] for k in np.unique(np.linspace(0, len(files) - 1, max_frames).round()
                                             .astype(int))]
    has_ffmpeg = animation.FFMpegWriter.isAvailable()
    if fmt == "auto":
        fmt = "mp4" if has_ffmpeg else "gif"
    if fmt == "mp4" and not has_ffmpeg:
        raise PlotError("--movie-format mp4 needs ffmpeg (apt-get install ffmpeg); gif needs none")
    frames = [Frame(f, (colour,)) for f in files]
    lo, hi = extent(frames)
    cmap, norm = norm_for(colour, frames)
    fig, a, first = draw(frames[0], colour, cmap, norm, lo, hi)
    shown = [first]

    def show(k):  # a new collection per frame: the particles' order and radii may change
        shown[0].remove()
        shown[0] = discs_of(frames[k], colour, cmap, norm, a)
        a.set_title(title_of(frames[k], colour))
        return shown

    anim = animation.FuncAnimation(fig, show, frames=len(frames), blit=False)
    path = os.path.join(figures_dir(run), f"particles_{colour}.{fmt}")
    fps = max(1, min(10, len(frames) // 4 or 1))
    writer = animation.FFMpegWriter(fps=fps) if fmt == "mp4" else animation.PillowWriter(fps=fps)
    anim.save(path, writer=writer, dpi=DPI if fmt == "mp4" else 80)
    written.append(path)
