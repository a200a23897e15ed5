#!/usr/bin/env bash
# One entry point for users and CI: install what is missing, build, then run or test.
#   scripts/setup.sh run    install, build, run examples/default.toml
#   scripts/setup.sh test   install, build, run every test
#   scripts/setup.sh build  install and build only
#   scripts/setup.sh bench  install, build, run the benchmarks (portable and -march=native)
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-build}

packages=(g++ cmake ninja-build git libtomlplusplus-dev libcli11-dev libfmt-dev libgtest-dev
          libbenchmark-dev libeigen3-dev pybind11-dev python3-pybind11 python3-numpy python3-pytest
          python3-vtk9 python3-matplotlib libopenmpi-dev openmpi-bin)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}" >/dev/null
fi

jobs=$(nproc)
[ -f build/build.ninja ] || cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$jobs"

case "$mode" in
  build) ;;
  run)   ./build/lsm run examples/default.toml --overwrite ;;
  test)  ctest --test-dir build --output-on-failure -j "$jobs" -LE long ;;  # long sweeps: ctest -L long
  bench)
    [ -f build-native/build.ninja ] || cmake -S . -B build-native -G Ninja -DCMAKE_BUILD_TYPE=Release \
        -DLSM_NATIVE=ON -DLSM_BUILD_TESTS=OFF -DLSM_BUILD_PYTHON=OFF >/dev/null
    cmake --build build-native -j "$jobs" --target bench_lattice bench_friction
    for b in bench_lattice bench_friction; do
      echo "== $b, portable build =="; ./build/$b
      echo "== $b, -march=native build =="; ./build-native/$b
    done
    scripts/bench.sh ;;
  *) echo "setup: unknown mode '$mode' (use run, test, build or bench)" >&2; exit 2 ;;
esac
