#!/bin/sh
# Strong scaling of distributed runs (issue 9): the same scenario (default bench/mpi_scaling.toml,
# the 1M bonded lattice) on 1 and 2 ranks (more with RANKS="1 2 4", oversubscribed past the cores),
# the loop's wall time per step from summary.json, the speed-up over 1 rank, the load average, and
# a check that the files of every rank count are the 1-rank run's (energy.csv, summary figures).
#   scripts/mpi_scaling.sh [SCENARIO] [--set key=value ...]
set -eu
cd "$(dirname "$0")/.."
LSM=${LSM:-./build/lsm}
SCENARIO=bench/mpi_scaling.toml
if [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; then SCENARIO=$1; shift; fi
RANKS=${RANKS:-"1 2"}
OUT=${OUT:-/tmp/lsm-mpi-scaling-$$}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
base=""
for np in $RANKS; do
  mpirun --oversubscribe --bind-to none -np "$np" "$LSM" run "$SCENARIO" -o "$OUT/np$np" --overwrite --threads 1 "$@" \
    > "$OUT.np$np.log" 2>&1 || { cat "$OUT.np$np.log"; exit 1; }
  load=$(uptime | sed 's/.*load average: //')
  /usr/bin/python3 - "$OUT" "$np" "$load" "${base:-$np}" <<'PY'
import json, sys
out, np, load, base = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
s = json.load(open(f"{out}/np{np}/summary.json"))
per = s["wall_seconds"] / s["steps"]
line = f"[ figures ] mpi {np} rank(s): {s['particles']} particles, {s['steps']} steps, {1e3 * per:.2f} ms per step"
if np != base:
    b = json.load(open(f"{out}/np{base}/summary.json"))
    line += f", {b['wall_seconds'] / s['wall_seconds']:.2f}x over {base} rank"
    same = open(f"{out}/np{np}/energy.csv").read() == open(f"{out}/np{base}/energy.csv").read()
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_seconds", "particle_steps_per_second", "provenance")}
    line += ", energy.csv and summary figures " + ("identical" if same and strip(s) == strip(b) else "DIFFER")
print(line + f" (load average {load})")
PY
  grep "lsm: mpi:" "$OUT.np$np.log" || true
  base=${base:-$np}
done
rm -rf "$OUT" "$OUT".np*.log
