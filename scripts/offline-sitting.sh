#!/usr/bin/env bash
# One sitting of the offline loop's speed targets (issue 11), BENCHMARKS.md's "one sitting"
# tables: the plain Python loop as the baseline at the start and at the end, and between them
# each `tuner` binary given, alternately, on the same commands (with two binaries, old and new
# meet the same moods of the host).
#
#   scripts/offline-sitting.sh OUTDIR TUNER [TUNER...]
#   e.g. scripts/offline-sitting.sh runs/sitting target/release/tuner
#
# Needs numpy for the baseline (`pip install numpy`). Prints one line a run: label, binary,
# wall and user seconds (GNU time). Nothing else should run meanwhile.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 OUTDIR TUNER [TUNER...]" >&2; exit 2; }
out=$1; shift
mkdir -p "$out"

python_loop() {
  python3 tuner/benches/closed_loop_numpy.py 3 | sed -n 's/^/python: /p'
}

timed() { # label binary args...
  local label=$1 bin=$2; shift 2
  /usr/bin/time -f "%e %U" -o "$out/time" "$bin" "$@" >/dev/null 2>"$out/stderr" ||
    { echo "$label $bin failed:" >&2; cat "$out/stderr" >&2; exit 1; }
  printf '%-10s %-40s wall %6s s  user %6s s\n' "$label" "$bin" $(cat "$out/time")
}

python_loop
for round in 1 2; do
  for bin in "$@"; do
    timed sweep256 "$bin" sweep --runs 256 --uncertainty 0 --threads 1 --no-plots \
      --out "$out/sweep256"
    timed sweep1000 "$bin" sweep --runs 1000 --uncertainty 20 --threads 0 --no-plots \
      --out "$out/sweep1000"
  done
done
for criterion in ise itse iae itae; do
  for bin in "$@"; do
    timed "gwo-$criterion" "$bin" gwo --criterion "$criterion" --out "$out/gwo-$criterion/gains.toml"
  done
done
for bin in "$@"; do
  timed robust32 "$bin" gwo --criterion iae --robust 32 --uncertainty 20 --delay-ms 3 \
    --out "$out/robust/gains.toml"
done
python_loop
