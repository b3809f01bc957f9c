#!/usr/bin/env bash
# Usage: scripts/bench_vs_mbrl.sh [--kernel K] [--baseline REV] [--out FILE]
# The planner against mbrl-lib (PyTorch, CPU, 2 threads) and against the same ensemble in
# plain PyTorch under torch.compile, side by side in one invocation: the references
# ../shared/bench/mbrl_lib_bench.py and ../shared/bench/torch_compile_bench.py, and ours
# (crates/mbrl examples plan_step --preset all and ensemble_forward at 200, 1,000, 2,000 and
# 10,000 rows per member, 2 threads), run alternately, twice. Each side's better round counts
# (a shared VM's neighbours slow either side at random); both rounds' ratios are printed.
# --kernel: ours, `auto` (the planner's default: the detected kernel, bf16 where the CPU has
# AVX512-BF16), `f32`, a kernel's name, or `both` (auto, then f32 if that is another kernel;
# the BENCH line is auto's).
# Prints a table of ratios (our speed / theirs) and as its last line
#   BENCH vs_mbrl kernel=<k> forward2k=<r> forward10k=<r> released=<r> default=<r> pets=<r>
#     compiled200=<r> compiled1000=<r> compiled2000=<r>
# (one line). Each round also runs the kernel_roof example (this CPU's register-only roofs
# and one 200 × 200 layer through each kernel, one thread). --baseline REV: also build REV's plan_step and ensemble_forward (a git
# worktree under target/) and run them in the same rounds: a table of our speed over REV's
# (the planner before a change, on this machine). The venv (torch, mbrl-lib and its dependencies from PyPI, several GB) is made
# once in ${LF_BENCH_VENV:-~/.cache/latent-flight/mbrl-venv}, outside the repository.
# The committed results/bench_vs_mbrl.md is
#   scripts/bench_vs_mbrl.sh --kernel "auto f32 avx2" --baseline b019900 --out results/bench_vs_mbrl.md
# (b019900: the planner before issue 16).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
kernel=auto
out=""
baseline=""
while [ $# -gt 0 ]; do
    case "$1" in
        --kernel) kernel="$2"; shift 2 ;;
        --baseline) baseline="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        *) echo "bench_vs_mbrl.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
bench="$root/../shared/bench"
[ -f "$bench/mbrl_lib_bench.py" ] || { echo "bench_vs_mbrl.sh: $bench/mbrl_lib_bench.py not found" >&2; exit 1; }
venv="${LF_BENCH_VENV:-$HOME/.cache/latent-flight/mbrl-venv}"
if ! "$venv/bin/python" -c "import torch, mbrl" 2>/dev/null; then
    echo "bench_vs_mbrl.sh: making the reference venv in $venv (once; the torch wheel is large)..." >&2
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet torch numpy gymnasium tqdm omegaconf hydra-core termcolor matplotlib
    "$venv/bin/pip" install --quiet --no-deps mbrl
fi
echo "bench_vs_mbrl.sh: building (cargo build --release -p mbrl --examples)..." >&2
cargo build --release -p mbrl --examples --quiet
kernels="$kernel"
if [ "$kernel" = both ]; then
    kernels=auto
    name() { target/release/examples/ensemble_forward --kernel "$1" --sizes 1 --threads 1 --rows 1 | sed -n 's/^kernels: \([^ ]*\).*/\1/p'; }
    if [ "$(name auto)" != "$(name f32)" ]; then
        kernels="auto f32"
    fi
fi
base_bin=""
if [ -n "$baseline" ]; then
    tree="$root/target/bench-baseline"
    rev=$(git rev-parse --verify "$baseline^{commit}")
    echo "bench_vs_mbrl.sh: building the baseline $rev (cargo build --release -p mbrl --examples)..." >&2
    git worktree remove --force "$tree" 2>/dev/null || rm -rf "$tree"
    git worktree add --detach "$tree" "$rev" >/dev/null 2>&1
    (cd "$tree" && CARGO_TARGET_DIR="$root/target/bench-baseline-target" cargo build --release -p mbrl --examples --quiet)
    base_bin="$root/target/bench-baseline-target/release/examples"
    git worktree remove --force "$tree"
fi
logs="$(mktemp -d)"
trap 'rm -rf "$logs"' EXIT
for round in 1 2; do
    echo "bench_vs_mbrl.sh: round $round: mbrl-lib..." >&2
    "$venv/bin/python" "$bench/mbrl_lib_bench.py" 2 > "$logs/mbrl.$round"
    echo "bench_vs_mbrl.sh: round $round: ours..." >&2
    for k in $kernels; do
        target/release/examples/plan_step --preset all --kernel "$k" > "$logs/plan.$k.$round"
        target/release/examples/ensemble_forward --kernel "$k" --threads 2 --rows 2000 \
            --sizes 200,1000,2000,10000 > "$logs/forward.$k.$round"
    done
    if [ -n "$base_bin" ]; then
        echo "bench_vs_mbrl.sh: round $round: the baseline..." >&2
        "$base_bin/plan_step" --preset all > "$logs/baseplan.$round"
        "$base_bin/ensemble_forward" --rows 2000 > "$logs/baseforward.$round"
    fi
    target/release/examples/kernel_roof > "$logs/roof.$round"
    echo "bench_vs_mbrl.sh: round $round: torch.compile..." >&2
    "$venv/bin/python" "$bench/torch_compile_bench.py" > "$logs/compile.$round"
done
python3 - "$logs" "$out" "$baseline" $kernels <<'PY'
import os, re, sys, platform, subprocess
logs, out, baseline, kernels = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
def read(name):
    return open(f"{logs}/{name}").read()
def theirs(r):
    t = read(f"mbrl.{r}")
    fwd = {int(m[0]): float(m[1]) for m in re.findall(r"rows/member=(\d+): ([\d.]+) ms", t)}
    plan = {int(m[0]): float(m[1]) for m in re.findall(r"CEM plan pop=(\d+) .*?median ([\d.]+) ms", t)}
    c = read(f"compile.{r}")
    comp = {int(m[0]): float(m[1]) for m in re.findall(r"rows/member=(\d+) compile: ([\d.]+) ms", c)}
    return {"forward2k": fwd[2000], "forward10k": fwd[10000], "released": plan[50],
            "default": plan[200], "pets": plan[500], "compiled200": comp[200],
            "compiled1000": comp[1000], "compiled2000": comp[2000]}, t.splitlines()[0]
def ours(k, r):
    p = read(f"plan.{k}.{r}")
    name = re.search(r"kernels: (\S+)", p).group(1).rstrip(",")
    plan = {m[0]: (float(m[1]), float(m[2])) for m in
            re.findall(r"^\s*\S+\s+(released|default|pets)\s+\d+\s+\d+\s+\d+\s+([\d.]+)\s+([\d.]+)", p, re.M)}
    f = read(f"forward.{k}.{r}")
    fwd = {int(m[0]): float(m[1]) for m in re.findall(r"^\s*\S+\s+(\d+)\s+2\s+([\d.]+)", f, re.M)}
    return name, {"forward2k": fwd[2000], "forward10k": fwd[10000], "released": plan["released"][0],
            "default": plan["default"][0], "pets": plan["pets"][0], "compiled200": fwd[200],
            "compiled1000": fwd[1000], "compiled2000": fwd[2000]}, plan
rows = ["forward2k", "forward10k", "released", "default", "pets", "compiled200", "compiled1000", "compiled2000"]
label = {"forward2k": "ensemble forward, 5 × 2k rows (vs mbrl-lib)",
         "forward10k": "ensemble forward, 5 × 10k rows (vs mbrl-lib)",
         "released": "plan step `released` (50 × 1 × 3 it.)",
         "default": "plan step `default` (200 × 5 × 4 it.)",
         "pets": "plan step `pets` (500 × 20 × 5 it.)",
         "compiled200": "forward, 200 rows/member (vs torch.compile)",
         "compiled1000": "forward, 1000 rows/member (vs torch.compile)",
         "compiled2000": "forward, 2000 rows/member (vs torch.compile)"}
th = [theirs(r) for r in (1, 2)]
cpu = "unknown CPU"
try:
    cpu = re.search(r"Model name:\s*(.*)", subprocess.run(["lscpu"], capture_output=True, text=True).stdout).group(1)
except Exception:
    pass
lines = [f"# The planner against mbrl-lib and torch.compile, side by side",
         "",
         f"`scripts/bench_vs_mbrl.sh --kernel \"{' '.join(kernels)}\"" + (f" --baseline {baseline}" if baseline else "") + "`, one invocation: each side run twice, alternately; "
         "each side's better round counts. Ratios are our speed over theirs (> 1: ours faster); "
         "absolute times vary between machines and runs, the ratios are what compare.",
         "",
         f"Machine: {cpu}, {th[0][1]}, 2 threads each side.", ""]
bench = None
for k in kernels:
    mine = [ours(k, r) for r in (1, 2)]
    name = mine[0][0]
    lines += [f"## Ours on the `{name}` kernel" + (" (the planner's default)" if k == "auto" else ""), "",
              "| work | ours ms (rounds) | theirs ms (rounds) | ratio, better rounds | ratio per round |",
              "|---|---|---|---|---|"]
    ratios = {}
    for row in rows:
        o = [m[1][row] for m in mine]
        t = [x[0][row] for x in th]
        ratio = min(t) / min(o)
        ratios[row] = ratio
        per = " / ".join(f"{t[i] / o[i]:.2f}" for i in range(2))
        lines.append(f"| {label[row]} | {o[0]:.2f} / {o[1]:.2f} | {t[0]:.2f} / {t[1]:.2f} | **{ratio:.2f}** | {per} |")
    p99 = {p: min(m[2][p][1] for m in mine) for p in ("released", "default", "pets")}
    p50 = {p: min(m[2][p][0] for m in mine) for p in ("released", "default", "pets")}
    lines += ["", "Plan step, ours, better round: " + ", ".join(
        f"`{p}` p50 {p50[p]:.2f} ms, p99 {p99[p]:.2f} ms" for p in ("released", "default", "pets")), ""]
    line = f"BENCH vs_mbrl kernel={name} " + " ".join(f"{r}={ratios[r]:.2f}" for r in rows)
    lines += ["```", line, "```", ""]
    bench = bench or line
roofs = []
for r in (1, 2):
    m = re.search(r"^BENCH kernel_roof (.*)$", read(f"roof.{r}"), re.M)
    roofs.append(dict(kv.split("=") for kv in m.group(1).split()))
names = {"fma512": "f32 FMA, zmm, register-only loop", "fma256": "f32 FMA, ymm, register-only loop",
         "dpbf16": "bf16 dot products (vdpbf16ps), zmm, register-only loop",
         "layer_f32": "a 200 × 200 SiLU layer of 96 rows, best f32 kernel",
         "layer_bf16": "the same layer on the bf16 kernel"}
lines += ["## This CPU's roofs against the kernels (`kernel_roof`, one thread, GFLOP/s)", "",
          "| what | rounds | better |", "|---|---|---|"]
for key, name in names.items():
    vals = [float(x[key]) for x in roofs]
    lines.append(f"| {name} | {vals[0]:.1f} / {vals[1]:.1f} | **{max(vals):.1f}** |")
lines.append("")
if baseline:
    # The baseline's own output formats: plan_step rows without a kernel column, and
    # ensemble_forward rows of (rows, threads, p50 ms, ...).
    def base(r):
        p = read(f"baseplan.{r}")
        plan = {m[0]: float(m[1]) for m in
                re.findall(r"^\s*(released|default|pets)\s+\d+\s+\d+\s+\d+\s+([\d.]+)\s+[\d.]+", p, re.M)}
        f = read(f"baseforward.{r}")
        fwd = {int(m[0]): float(m[1]) for m in re.findall(r"^\s*(\d+)\s+2\s+([\d.]+)", f, re.M)}
        return {"forward2k": fwd[2000], "forward10k": fwd[10000], "released": plan["released"],
                "default": plan["default"], "pets": plan["pets"]}
    bs = [base(r) for r in (1, 2)]
    lines += [f"## Ours against the planner at `{baseline}`, same machine, same rounds", "",
              "| work | " + " | ".join(f"`{ours(k, 1)[0]}` ratio" for k in kernels) + " | baseline ms (rounds) |",
              "|---|" + "---|" * len(kernels) + "---|"]
    for row in ["forward2k", "forward10k", "released", "default", "pets"]:
        t = [b[row] for b in bs]
        cells = [f"**{min(t) / min(ours(k, r)[1][row] for r in (1, 2)):.2f}**" for k in kernels]
        lines.append(f"| {label[row].replace(' (vs mbrl-lib)', '')} | " + " | ".join(cells) + f" | {t[0]:.2f} / {t[1]:.2f} |")
    lines.append("")
text = "\n".join(lines)
print(text)
if out:
    open(out, "w").write(text + "\n")
print(bench)
PY
