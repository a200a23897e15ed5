#!/bin/sh
# Strong scaling of the stick-slip experiment on N ranks (issue 9): bench/mpi_stick_slip.toml
# (131,072 particles, 1,900 steps, about 1,000 contacts on the fault) on each rank count of RANKS
# (default "1 2"), REPEAT rounds (default 3) of all counts in turn; prints each run's wall time
# (summary.json), the speed-up over the first count and the load average, checks that every
# file of each run (energy.csv, series.csv, events.csv, plates.csv, contacts.csv, summary figures)
# is the first count's, and ends with each count's median speed-up over the rounds.
#   scripts/mpi_stick_slip_scaling.sh
#   REPEAT=1 RANKS="1 2 4" scripts/mpi_stick_slip_scaling.sh
set -eu
cd "$(dirname "$0")/.."
LSM=${LSM:-./build/lsm}
RANKS=${RANKS:-"1 2"}
REPEAT=${REPEAT:-3}
OUT=${OUT:-/tmp/lsm-mpi-stick-slip-$$}
SCENARIO=${SCENARIO:-bench/mpi_stick_slip.toml}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_mpi_yield_when_idle=${YIELD:-1}  # as scripts/mpi_scaling.sh
mkdir -p "$OUT"
rm -f "$OUT/speedups.txt"
for round in $(seq "$REPEAT"); do
  base=""
  for np in $RANKS; do
    mpirun --oversubscribe --bind-to none -np "$np" "$LSM" run "$SCENARIO" -o "$OUT/np$np" --overwrite --threads 1 \
      > "$OUT/np$np.log" 2>&1 || { cat "$OUT/np$np.log"; exit 1; }
    load=$(uptime | sed 's/.*load average: //')
    /usr/bin/python3 - "$OUT" "$np" "${base:-$np}" "$round" "$load" <<'PY'
import json, sys
from pathlib import Path
sys.path.insert(0, "tests/mpi")
from run_equivalence import compare
out, np, base, rnd, load = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
s = json.load(open(f"{out}/np{np}/summary.json"))
line = f"[ figures ] round {rnd}: stick-slip on {np} rank(s): {s['particles']} particles, {s['steps']} steps in {s['wall_seconds']:.2f} s"
if np != base:
    b = json.load(open(f"{out}/np{base}/summary.json"))
    up = b["wall_seconds"] / s["wall_seconds"]
    line += f", {up:.2f}x over {base} rank"
    with open(f"{out}/speedups.txt", "a") as f:
        f.write(f"{np} {up}\n")
print(line + f" (load average {load})")
if np != base:
    compare(Path(f"{out}/np{base}"), Path(f"{out}/np{np}"), f"{np} ranks", checkpoint=False)
PY
    base=${base:-$np}
  done
done
/usr/bin/python3 scripts/median_speedups.py "$OUT/speedups.txt" "stick-slip on"
rm -rf "$OUT"
