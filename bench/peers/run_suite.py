#!/usr/bin/python3
"""The performance suite against the PyTorch peer (bench/peers/README.md).

For each thread count: bench_peer_reference exports the cpu-preset StableIDM and times a train
step and a stream push in C++; stableidm_peer.py times the same two things in Python on the same
weights and inputs (line conv as shifted tensor ops, and as a depthwise conv2d); both measure the
SGEMM rate. Then the FLOPs of both steps (stableidm_peer.py --flops) turn times into a fraction of
the compute limit. Writes OUT/suite.json and prints the markdown tables.

  /usr/bin/python3 bench/peers/run_suite.py --exe build/bench/bench_peer_reference --out /tmp/peer
"""

import argparse
import json
import os
import shutil
import subprocess
import sys

STEPS = ("train_step", "head_step", "stream_push")
PEER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "stableidm_peer.py")


def pinned(threads):
    """Environment and command prefix that hold a process to `threads` cores: OpenBLAS's own
    pool (libopenblas0-pthread ignores torch.set_num_threads), OpenMP and MKL sized to it, and
    the process bound to cores 0..threads-1 (taskset), so "1 thread" is one core on both sides."""
    env = dict(os.environ)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = str(threads)
    prefix = []
    if shutil.which("taskset") and threads <= (os.cpu_count() or 1):
        prefix = ["taskset", "-c", f"0-{threads - 1}" if threads > 1 else "0"]
    return env, prefix


def run(cmd, threads=None):
    env, prefix = pinned(threads) if threads else (None, [])
    print("+ " + " ".join(prefix + cmd), flush=True)
    out = subprocess.run(prefix + cmd, check=True, stdout=subprocess.PIPE, text=True,
                         env=env).stdout
    sys.stdout.write(out)
    return out


def uptime():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def read(path):
    with open(path) as f:
        return json.load(f)


def summary(ms):
    s = sorted(ms)
    return {"median_ms": s[len(s) // 2], "min_ms": s[0], "reps": len(s), "all_ms": ms}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--exe", required=True, help="bench_peer_reference")
    ap.add_argument("--out", required=True, help="work folder")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reps", type=int, default=10, help="timed train steps per side")
    ap.add_argument("--stream-reps", type=int, default=50, help="timed stream pushes per side")
    ap.add_argument("--rounds", type=int, default=2, help="C++ / Python alternations")
    ap.add_argument("--sgemm-n", type=int, default=2048)
    ap.add_argument("--preset", default="cpu")
    args = ap.parse_args()
    py = sys.executable
    suite = {"load_before": uptime(), "preset": args.preset, "rows": {}}
    for t in args.threads:
        d = os.path.join(args.out, f"threads{t}")
        common = ["--threads", str(t), "--reps", str(args.reps),
                  "--stream-reps", str(args.stream_reps)]
        row = {"load_start": uptime(), "rounds": args.rounds}
        sides = {"cpp": ([args.exe, "--out", d, "--preset", args.preset] + common,
                         "cpp_timing.json"),
                 "python": ([py, PEER, "--run", d, "--time"] + common, "python_timing.json"),
                 "python_depthwise": ([py, PEER, "--run", d, "--time", "--line-conv", "depthwise"]
                                      + common, "python_timing_depthwise.json")}
        # Rounds interleave the sides, so that a change of the machine's load hits all of them.
        rounds = {}
        for _ in range(args.rounds):
            for side, (cmd, name) in sides.items():
                run(cmd, t)
                timing = read(os.path.join(d, "peer", name))
                for step in STEPS:
                    row.setdefault(side, {}).setdefault(step, []).extend(timing[step]["all_ms"])
                    rounds.setdefault(side, {}).setdefault(step, []).append(
                        timing[step]["median_ms"])
        for side in sides:
            row[side] = {step: summary(ms) for step, ms in row[side].items()}
            for step in STEPS:
                row[side][step]["round_medians_ms"] = rounds[side][step]
        row["sgemm_cpp"] = json.loads(run([args.exe, "--sgemm", str(args.sgemm_n),
                                           "--threads", str(t)], t))
        row["sgemm_python"] = json.loads(run([py, PEER, "--sgemm", str(args.sgemm_n),
                                              "--threads", str(t)], t))
        row["load_end"] = uptime()
        suite["rows"][str(t)] = row
    last = os.path.join(args.out, f"threads{args.threads[-1]}")
    run([py, PEER, "--run", last, "--flops"])
    suite["flops"] = read(os.path.join(last, "peer", "flops.json"))
    suite["load_after"] = uptime()
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "suite.json"), "w") as f:
        json.dump(suite, f, indent=2)

    med = lambda r, k: r[k]["median_ms"]  # noqa: E731
    print(f"\nload average (1/5/15 min): before {suite['load_before']}, "
          f"after {suite['load_after']}\n")
    print("median (min) of the pooled reps; Python / C++: how many times faster C++ is, the "
          "ratio of the pooled medians [lowest - highest of the per-round ratios]\n")
    print("| step | threads | C++ ms | Python ms | Python / C++ | Python depthwise ms "
          "| Python depthwise / C++ |")
    print("|---|---|---|---|---|---|---|")
    mn = lambda r, k: r[k]["min_ms"]  # noqa: E731

    def spread(r, side, step):
        ratios = [p / c for p, c in zip(r[side][step]["round_medians_ms"],
                                        r["cpp"][step]["round_medians_ms"])]
        return f"[{min(ratios):.2f} - {max(ratios):.2f}]"

    for step in STEPS:
        for t, r in suite["rows"].items():
            c, p, q = med(r["cpp"], step), med(r["python"], step), med(r["python_depthwise"], step)
            c0, p0, q0 = mn(r["cpp"], step), mn(r["python"], step), mn(r["python_depthwise"], step)
            print(f"| {step} | {t} | {c:.2f} ({c0:.2f}) | {p:.2f} ({p0:.2f}) | "
                  f"{p / c:.2f} {spread(r, 'python', step)} | {q:.2f} ({q0:.2f}) | "
                  f"{q / c:.2f} {spread(r, 'python_depthwise', step)} |")
    fl = suite["flops"]
    # The limit uses the better of the two SGEMM measurements (same library, same machine).
    print("\n(min ms: the least contended rep)\n")
    print("| step | threads | GFLOP | SGEMM GFLOP/s (C++ / Python) | limit ms | C++ min ms "
          "| % of limit | Python min ms | % of limit |")
    print("|---|---|---|---|---|---|---|---|---|")
    for step, key in (("train_step", "train_step_flops"), ("stream_push", "stream_push_flops")):
        for t, r in suite["rows"].items():
            rate = max(r["sgemm_cpp"]["gflops"], r["sgemm_python"]["gflops"])
            limit_ms = fl[key] / (rate * 1e9) * 1e3
            c, p = mn(r["cpp"], step), mn(r["python"], step)
            print(f"| {step} | {t} | {fl[key] / 1e9:.3f} | {r['sgemm_cpp']['gflops']:.1f} / "
                  f"{r['sgemm_python']['gflops']:.1f} | {limit_ms:.2f} | {c:.2f} | "
                  f"{100 * limit_ms / c:.1f} | {p:.2f} | {100 * limit_ms / p:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
