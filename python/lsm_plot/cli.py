"""`lsm plot DIR`: every figure that the files of a run folder allow, into DIR/figures/*.png; the
files written are printed one per line. Bad input: one line "lsm plot: error: ..." and exit 2."""
import argparse
import sys

from .run_files import PlotError, Run

EXIT_BAD_INPUT = 2


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, like lsm's own errors
        print(f"lsm plot: error: {message} (see lsm plot --help)", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


def parse(argv):
    p = Parser(prog="lsm plot", description=__doc__.split("\n\n")[0].replace("\n", " "))
    p.add_argument("dir", help="the run's output folder")
    p.add_argument("--color", "--colour", dest="color", default="broken_bonds",
                   help="colour of the particle pictures: broken_bonds, speed, heat, a "
                        "comma-separated list of them, or all (default broken_bonds)")
    p.add_argument("--snapshots", default="first,last",
                   help="snapshots to picture: first, last, all or indices into the series "
                        "(negative from the end), comma-separated (default first,last)")
    p.add_argument("--movie", action="store_true",
                   help="also animate the snapshot series (coloured by the first --color)")
    p.add_argument("--movie-format", choices=("auto", "gif", "mp4"), default="auto",
                   help="gif (Pillow), mp4 (needs ffmpeg); auto: mp4 when ffmpeg is installed")
    p.add_argument("--movie-frames", type=int, default=100,
                   help="at most this many frames, evenly spaced over the series (default 100)")
    return p.parse_args(argv)


def colours(spec):
    from .particles import COLOURS
    chosen = list(COLOURS) if spec == "all" else [c.strip() for c in spec.split(",")]
    for c in chosen:
        if c not in COLOURS:
            raise PlotError(f"--color: '{c}' is not one of {', '.join(COLOURS)} or all")
    return list(dict.fromkeys(chosen))


def plot(args):
    """Draws everything the run folder allows; returns the paths written."""
    run = Run(args.dir)
    chosen = colours(args.color)
    if args.movie_frames < 1:
        raise PlotError("--movie-frames must be at least 1")
    from . import budget, experiments, particles
    from .vtu import SnapshotError, snapshot_files
    try:  # the options are checked before anything is drawn
        files = snapshot_files(run.folder)
    except SnapshotError as e:
        raise PlotError(str(e))
    pictured = [files[k] for k in particles.choose(args.snapshots, len(files))] if files else []
    written = []
    budget.energy_budget(run, written)
    budget.contact_states(run, written)
    experiments.experiment_figures(run, written)
    try:
        particles.pictures(run, written, chosen, pictured)
        if args.movie:  # one movie per colour asked for
            for colour in chosen:
                particles.movie(run, written, colour, args.movie_format, args.movie_frames)
    except SnapshotError as e:
        raise PlotError(str(e))
    if run.experiment == "dem-compare":  # and each sub-run's own figures (the crack pictures)
        from .compare import sub_runs
        for folder in sub_runs(run):
            written.extend(plot(argparse.Namespace(**{**vars(args), "dir": folder, "movie": False})))
    if not written:
        raise PlotError(f"nothing to plot in '{args.dir}' (energy.csv and the snapshots are empty "
                        "or absent)")
    return written


def main(argv=None):
    args = parse(sys.argv[1:] if argv is None else argv)
    try:
        written = plot(args)
    except PlotError as e:
        print(f"lsm plot: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in written:
        print(path)
    return 0
