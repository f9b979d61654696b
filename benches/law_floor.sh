#!/usr/bin/env bash
# How far the compiled bonded law is from this CPU's limits, without the host's timing noise.
#
# Samples `bench explicit` on the 102x12x6 parallel-bond beam with perf, takes the hottest loop of
# the force pass (the law's groups of eight slots), and asks llvm-mca's model of this CPU how many
# cycles one trip needs at least (its resources alone: FP pipes, load and store ports). Prints the
# loop's instruction mix (spills are the loads and stores off %rsp), that bound per bond, and the
# loop's share of the step's samples next to the measured ns per bond update.
#
# Usage: benches/law_floor.sh [GHz]      (clock for the ns figure; default: read from /proc/cpuinfo)
# Needs: perf and llvm-mca (Debian: apt-get install linux-perf llvm-14), python3, a release build.
set -euo pipefail
cd "$(dirname "$0")/.."
ghz=${1:-$(awk -F: '/cpu MHz/ {printf "%.3f", $2 / 1000; exit}' /proc/cpuinfo)}
mca=$(command -v llvm-mca || command -v llvm-mca-14 || true)
[ -n "$mca" ] || { echo "law_floor: llvm-mca not found (apt-get install llvm-14)" >&2; exit 2; }
command -v perf >/dev/null || { echo "law_floor: perf not found (apt-get install linux-perf)" >&2; exit 2; }
cargo build --release --quiet
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bench="target/release/bbr-dem bench explicit --no-convergence --no-paper --repeats 3 --threads 1"
# No build-id cache: a stale cached copy of an earlier build would be annotated instead.
RAYON_NUM_THREADS=1 perf record -q --no-buildid-cache -o "$work/perf.data" $bench --only "102x12x6 parallel" \
  >"$work/bench.txt" 2>&1
unit=$(grep -o '[a-z0-9]* vector unit' "$work/bench.txt" | cut -d' ' -f1)
case "$unit" in
  avx512) sym=chunk_avx512 ;;
  avx2) sym=chunk_avx2 ;;
  *) echo "law_floor: the force pass runs one slot at a time here ($unit)" >&2; exit 2 ;;
esac
perf report -i "$work/perf.data" --no-children --sort sym --stdio 2>/dev/null >"$work/report.txt"
perf annotate -i "$work/perf.data" --stdio -s "bbr_dem::solver::explicit::forces::$sym" \
  2>/dev/null >"$work/annotate.txt"
python3 - "$work" <<'EOF'
import collections, re, sys
work = sys.argv[1]
rows = []
for line in open(f"{work}/annotate.txt"):
    m = re.match(r"\s+([\d.]+)\s*:\s+([0-9a-f]+):\s+(\S+)\s*(.*)", line)
    if m:
        rows.append((float(m.group(1)), int(m.group(2), 16), m.group(3), m.group(4).strip()))
rows.sort(key=lambda r: r[1])
jumps = [(a, int(m.group(1), 16)) for _, a, op, args in rows if op.startswith("j")
         for m in [re.match(r"([0-9a-f]+)", args)] if m]
# Basic blocks: a jump ends one, a jump target starts one.
targets = {t for _, t in jumps}
blocks, cur = [], []
for r in rows:
    if r[1] in targets and cur:
        blocks.append(cur)
        cur = []
    cur.append(r)
    if r[2].startswith("j"):
        blocks.append(cur)
        cur = []
blocks.append(cur)
# The law's loop: the smallest loop holding over half of the routine's samples.
best = None
for a, t in jumps:
    if t < a:
        inside = [r for r in rows if t <= r[1] <= a]
        share = sum(r[0] for r in inside)
        if share > 50 and (best is None or len(inside) < best[0]):
            best = (len(inside), t, a, share)
if best is None:
    sys.exit("law_floor: no loop holds half of the force pass's samples")
_, lo, hi, share = best
# Its hot blocks (cold ones are the exact-law fallbacks).
hot = [r for b in blocks if b and lo <= b[0][1] <= hi and sum(x[0] for x in b) / len(b) > 0.004
       for r in b]
mix = collections.Counter()
for _, _, op, args in hot:
    if "(%" not in args:
        continue
    kind = "store" if args.endswith(")") and op.startswith(("mov", "vmov")) else "load"
    mix[kind + (" spill" if "(%rsp" in args else "")] += 1
with open(f"{work}/loop.s", "w") as f:
    for _, _, op, args in hot:
        if not op.startswith("j"):
            args = re.sub(r"-?0x[0-9a-f]+\(%rip\)", "0(%rip)", re.sub(r"\s*#.*", "", args))
            f.write(f"{op} {args}\n")
# Samples of the step's routines, and of the force pass's among them (percent of all).
step = routine = 0.0
for line in open(f"{work}/report.txt"):
    m = re.match(r"\s+([\d.]+)%.*solver::explicit::(forces|integrate|fire)(::chunk_avx)?", line)
    if m:
        step += float(m.group(1))
        routine += float(m.group(1)) if m.group(3) else 0.0
print(f"loop: {len(hot)} instructions per 8 slots; loads {mix['load'] + mix['load spill']} "
      f"({mix['load spill']} off the stack), stores {mix['store'] + mix['store spill']} "
      f"({mix['store spill']} off the stack)")
muls = sum(1 for _, _, op, _ in hot if re.match(r"v(mul|f(n)?m(add|sub))\w*p[ds]$", op))
print(f"multiplies and fused multiply-adds: {muls} per 8 slots, {muls / 2 / 8:.1f} cycles per slot "
      f"on two FMA pipes even without a single spill")
print(f"share of the step's samples: {share * routine / step:.0f} %")
EOF
"$mca" -mcpu=native -iterations=100 "$work/loop.s" 2>/dev/null >"$work/mca.txt"
cycles=$(awk '/Block RThroughput/ {print $3}' "$work/mca.txt")
host=$( (llc --version || llc-14 --version) 2>/dev/null | awk '/Host CPU/ {print $3}' || true)
awk -v c="$cycles" -v g="$ghz" -v h="${host:-native}" 'BEGIN {
  printf "llvm-mca (%s model): at least %.1f cycles per 8 slots = %.1f cycles, %.2f ns per bond at %.2f GHz\n",
    h, c, c / 8, c / 8 / g, g }'
grep '^| 102x12x6' "$work/bench.txt" | awk -F'|' '{printf "measured: %s ns per bond update (whole step)\n", $6}'
