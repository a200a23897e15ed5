#!/bin/sh
# Strong scaling of distributed runs (issue 9): the same scenario (default bench/mpi_scaling.toml,
# the 1M bonded lattice) on 1 and 2 ranks (more with RANKS="1 2 4", oversubscribed past the cores),
# the loop's wall time per step from summary.json, the speed-up over 1 rank, the load average, and
# a check that the files of every rank count are the 1-rank run's (energy.csv, summary figures).
# WEAK=NY: weak scaling instead, lattice.ny = NY x ranks (the same strip of rows per rank; compare
# the time per step, the files differ as the models do).
#   scripts/mpi_scaling.sh [SCENARIO] [--set key=value ...]
set -eu
cd "$(dirname "$0")/.."
LSM=${LSM:-./build/lsm}
SCENARIO=bench/mpi_scaling.toml
if [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; then SCENARIO=$1; shift; fi
RANKS=${RANKS:-"1 2"}
OUT=${OUT:-/tmp/lsm-mpi-scaling-$$}
# The runs' folders and logs go at the end, also when a run fails (its log printed first).
trap 'rm -rf "$OUT" "$OUT".np*.log' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
# A rank waiting in a collective yields its core (a machine shared with other work: spinning ranks
# take the cores the others need); YIELD=0 for the default busy wait.
export OMPI_MCA_mpi_yield_when_idle=${YIELD:-1}
base=""
WEAK=${WEAK:-}
for np in $RANKS; do
  weak=""
  [ -n "$WEAK" ] && weak="--set lattice.ny=$((WEAK * np))"
  # shellcheck disable=SC2086
  mpirun --oversubscribe --bind-to none -np "$np" "$LSM" run "$SCENARIO" -o "$OUT/np$np" --overwrite --threads 1 "$@" $weak \
    > "$OUT.np$np.log" 2>&1 || { cat "$OUT.np$np.log"; exit 1; }
  load=$(uptime | sed 's/.*load average: //')
  /usr/bin/python3 - "$OUT" "$np" "$load" "${base:-$np}" "$WEAK" <<'PY'
import json, os, sys
out, np, load, base, weak = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), sys.argv[5]
s = json.load(open(f"{out}/np{np}/summary.json"))
per = s["wall_seconds"] / s["steps"]
line = f"[ figures ] mpi {np} rank(s): {s['particles']} particles, {s['steps']} steps, {1e3 * per:.2f} ms per step"
if np != base and weak:
    b = json.load(open(f"{out}/np{base}/summary.json"))
    eff = (b["wall_seconds"] / b["steps"]) / per
    line += f", weak-scaling efficiency {eff:.2f} over {base} rank ({s['particles'] // np} particles a rank)"
    line += f"{', OVERSUBSCRIBED: ' + str(np) + ' ranks on ' + str(os.cpu_count()) + ' cores' if np > os.cpu_count() else ''}"
elif np != base:
    b = json.load(open(f"{out}/np{base}/summary.json"))
    line += f", {b['wall_seconds'] / s['wall_seconds']:.2f}x over {base} rank"
    same = open(f"{out}/np{np}/energy.csv").read() == open(f"{out}/np{base}/energy.csv").read()
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_seconds", "particle_steps_per_second", "peak_memory_bytes", "provenance")}
    line += ", energy.csv and summary figures " + ("identical" if same and strip(s) == strip(b) else "DIFFER")
print(line + f" (load average {load})")
PY
  grep "lsm: mpi:" "$OUT.np$np.log" || true
  base=${base:-$np}
done
