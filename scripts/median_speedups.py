"""The median speed-up per rank count over a scaling script's rounds: each line of FILE is
`ranks speed-up`; prints one `[ figures ]` line per rank count, labelled LABEL.
usage: median_speedups.py FILE LABEL"""
import statistics
import sys

ups = {}
for line in open(sys.argv[1]):
    n, u = line.split()
    ups.setdefault(int(n), []).append(float(u))
for n, u in sorted(ups.items()):
    print(f"[ figures ] {sys.argv[2]} {n} ranks over {len(u)} round(s): median {statistics.median(u):.2f}x "
          f"(each: {', '.join(f'{x:.2f}' for x in u)})")
