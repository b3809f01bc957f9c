#!/usr/bin/env bash
# Usage: scripts/preset_budget.sh [--config FILE] [--kernels "auto f32"]
#            [--presets "released default pets"] [--seeds "1"] [--lockstep] [--out FILE]
# Which planner preset fits the control period on this machine, measured the way it flies:
# for each kernel and preset, one real-time flight of the mission (default
# config/default.toml: the whole process set, the latent estimator planning beside the
# planner on the same two cores) with its [mpc_planner] set to the preset (the plan_step
# presets: released 50 × 1 × 3, default 200 × 5 × 4, pets 500 × 20 × 5) and the kernel. From
# each log (analyze --json): plan time p50/p99 against the mission's budget_ms, the plans the
# budget cut short, missed deadlines and the tracking error. Prints a table and, last,
#   BENCH preset_budget largest_within_budget=<preset|none> kernel=<k>
# for the first kernel: the largest preset none of whose plans the budget cut short and
# whose p99 stays within it (over every seed). --seeds: one flight per [launch] seed.
# --lockstep: the deterministic clock instead (no budget: every plan runs all its
# iterations; what it compares is the flights, e.g. the kernels' tracking errors). The
# committed results are
#   scripts/preset_budget.sh --out results/preset_budget.md
#   scripts/preset_budget.sh --lockstep --presets default --seeds "1 2 3 4 5 6 7 8" \
#       --kernels "f32 avx512-bf16" --out results/kernel_flights.md
# Missions and logs of each flight stay in target/preset_budget/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
config=config/default.toml
kernels="auto f32"
presets="released default pets"
seeds="1"
lockstep=()
out=""
# The command as given, quoted where an argument has spaces (for the report).
given=""
for a in "$@"; do
    case "$a" in *" "*) given+=" \"$a\"" ;; *) given+=" $a" ;; esac
done
given="${given# }"
while [ $# -gt 0 ]; do
    case "$1" in
        --config) config="$2"; shift 2 ;;
        --kernels) kernels="$2"; shift 2 ;;
        --presets) presets="$2"; shift 2 ;;
        --seeds) seeds="$2"; shift 2 ;;
        --lockstep) lockstep=(--lockstep); shift ;;
        --out) out="$2"; shift 2 ;;
        *) echo "preset_budget.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
[ -f "$config" ] || { echo "preset_budget.sh: $config: no such file" >&2; exit 2; }
echo "preset_budget.sh: building (cargo build --release)..." >&2
cargo build --release --workspace --bins --quiet
work="$root/target/preset_budget"
rm -rf "$work"
mkdir -p "$work"
# The mission's model (trained on first use, as a run does).
target/release/launch model --config "$config" >/dev/null
for k in $kernels; do
    for p in $presets; do
      for seed in $seeds; do
        run="$k-$p-$seed"
        mission="$work/$run.toml"
        python3 - "$config" "$mission" "$p" "$k" "$work/logs-$run" "$seed" <<'PY'
import os, re, sys
src, dst, preset, kernel, logs, seed = sys.argv[1:]
presets = {"released": (50, 10, 3, 1), "default": (200, 20, 4, 5), "pets": (500, 50, 5, 20)}
pop, elites, iters, particles = presets[preset]
here = os.path.dirname(os.path.abspath(src))
text = open(src).read()
# Paths in the mission are relative to it: make them absolute for the copy.
def absolute(m):
    return f'{m.group(1)}"{os.path.normpath(os.path.join(here, m.group(2)))}"'
text = re.sub(r'^((?:path|iceoryx2_config)\s*=\s*)"([^"]+(?:\.safetensors|\.toml))"', absolute, text, flags=re.M)
text = re.sub(r'^(dir\s*=\s*)"([^"]+)"', lambda m: f'{m.group(1)}"{logs}"', text, flags=re.M)
text = re.sub(r'^(seed\s*=\s*)\d+', lambda m: f"{m.group(1)}{seed}", text, count=1, flags=re.M)
head, sec = text.split("[mpc_planner]", 1)
nxt = re.search(r"^\[", sec, re.M)
body, rest = (sec[:nxt.start()], sec[nxt.start():]) if nxt else (sec, "")
for key, val in (("population", pop), ("elites", elites), ("iterations", iters),
                 ("particles", particles), ("kernel", f'"{kernel}"')):
    if re.search(rf"^{key}\s*=", body, re.M):
        body = re.sub(rf"^{key}\s*=.*$", f"{key} = {val}", body, flags=re.M)
    else:
        body = body.rstrip("\n") + f"\n{key} = {val}\n\n"
open(dst, "w").write(head + "[mpc_planner]" + body + rest)
PY
        echo "preset_budget.sh: flying $p on $k, seed $seed..." >&2
        if scripts/launch.sh --config "$mission" --no-build "${lockstep[@]}" > "$work/$run.out" 2> "$work/$run.err"; then
            log=$(sed -n 's/^log: //p' "$work/$run.out" | tail -1)
            target/release/analyze --json "$log" > "$work/$run.json"
        else
            echo "preset_budget.sh: the $p flight on $k (seed $seed) failed (see $work/$run.err)" >&2
            echo '{"failed": true}' > "$work/$run.json"
        fi
      done
    done
done
python3 - "$work" "$config" "$out" "$kernels" "$presets" "$seeds" "${#lockstep[@]}" "$given" <<'PY'
import json, re, sys, subprocess
work, config, out = sys.argv[1], sys.argv[2], sys.argv[3]
kernels, presets, seeds = sys.argv[4].split(), sys.argv[5].split(), sys.argv[6].split()
lockstep = sys.argv[7] != "0"
sec = open(config).read().split("[mpc_planner]", 1)[1]
budget = float(re.search(r"^budget_ms\s*=\s*([\d.]+)", sec, re.M).group(1))
cpu = "unknown CPU"
try:
    cpu = re.search(r"Model name:\s*(.*)", subprocess.run(["lscpu"], capture_output=True, text=True).stdout).group(1)
except Exception:
    pass
size = {"released": "50 × 1 × 3", "default": "200 × 5 × 4", "pets": "500 × 20 × 5"}
args = sys.argv[8]
clock = "lockstep" if lockstep else "real-time"
lines = [f"# Planner presets and kernels in flight ({clock}, estimator running)", "",
         f"`scripts/preset_budget.sh{' ' + args if args else ''}` on {cpu}, 2 cores: one {clock} flight of `{config}` per kernel, "
         f"preset and seed, the latent estimator beside the planner on the same cores; the plan budget is "
         f"{budget:.0f} ms of the 250 ms period (plans it cuts short send the best answer so far"
         + ("; lockstep plans always run every iteration" if lockstep else "") + ").", "",
         "| kernel | preset (pop × particles × iterations) | seed | plan p50 ms | plan p99 ms | cut short | missed deadlines | tracking error px | latent at the end (truth) |",
         "|---|---|---|---|---|---|---|---|---|"]
best, fits_all = {}, {}
def f1(v):
    return "-" if v is None else f"{v:.1f}"
def used(run):
    # The kernel the planner's startup log names.
    try:
        m = re.search(r"rollouts on the (\S+) inference kernel", open(f"{work}/{run}.err").read())
        return m.group(1) if m else "?"
    except OSError:
        return "?"
for k in kernels:
    for p in presets:
        for seed in seeds:
            j = json.load(open(f"{work}/{k}-{p}-{seed}.json"))
            if j.get("failed"):
                lines.append(f"| {k} | {p} ({size[p]}) | {seed} | flight failed (see target/preset_budget/{k}-{p}-{seed}.err) | | | | | |")
                fits_all[(k, p)] = False
                continue
            fits = j["plans_cut_short"] == 0 and j["plan_ms_p99"] is not None and j["plan_ms_p99"] <= budget
            fits_all[(k, p)] = fits_all.get((k, p), True) and fits
            lat = j["latent_final"]
            latent = "-" if lat is None else f"{lat:.2f} ({f1(j['latent_truth'])})"
            name = used(f"{k}-{p}-{seed}")
            label = k if name == k else f"{k} ({name})"
            lines.append(f"| {label} | {p} ({size[p]}) | {seed} | {f1(j['plan_ms_p50'])} | {f1(j['plan_ms_p99'])} | "
                         f"{j['plans_cut_short']} of {j['plans']} | {j['missed_deadlines']} | "
                         f"{f1(j['tracking_error_px'])} | {latent} |")
        if fits_all.get((k, p)):
            best[k] = p
# Paired over seeds: each preset's tracking error on every kernel against the first's.
if len(seeds) > 1:
    lines += ["", "Tracking error against the first kernel's, paired by seed (mean difference ± its standard error):", ""]
    for p in presets:
        for k in kernels[1:]:
            d = []
            for seed in seeds:
                a = json.load(open(f"{work}/{kernels[0]}-{p}-{seed}.json"))
                b = json.load(open(f"{work}/{k}-{p}-{seed}.json"))
                if a.get("tracking_error_px") is not None and b.get("tracking_error_px") is not None:
                    d.append(b["tracking_error_px"] - a["tracking_error_px"])
            if len(d) > 1:
                mean = sum(d) / len(d)
                sd = (sum((x - mean) ** 2 for x in d) / (len(d) - 1)) ** 0.5
                se = sd / len(d) ** 0.5
                t = mean / se if se > 0 else float("inf")
                lines.append(f"- {p}, {k} − {kernels[0]}: {mean:+.2f} ± {se:.2f} px over {len(d)} seeds (t = {t:.1f})")
lines += ["", "Largest preset within the budget (none of its plans cut short, p99 ≤ budget): " +
          ", ".join(f"`{k}`: {best.get(k, 'none')}" for k in kernels), ""]
line = f"BENCH preset_budget largest_within_budget={best.get(kernels[0], 'none')} kernel={kernels[0]}"
lines += ["```", line, "```"]
text = "\n".join(lines)
print(text)
if out:
    open(out, "w").write(text + "\n")
print(line)
PY
