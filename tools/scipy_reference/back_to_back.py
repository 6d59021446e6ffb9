#!/usr/bin/env python3
"""Times scipy's RK45 and mudpen's two engines on the V1 baseline stage, back to back.

    cargo build --release --example profile_stage
    python tools/scipy_reference/back_to_back.py --rounds 5

Each round times, in turn: `stage.py`'s model under solve_ivp(RK45, rtol 1e-6, atol 1e-8)
(the median of --runs stages), then `profile_stage 1e-6 N - native` and `... diffsol` (each the
mean of N stages in one process). Alternating the three in every round keeps a shared
machine's load changes from favouring one of them. It prints every round and the medians over
the rounds, and the ratios scipy / mudpen. Wall-clock figures on a shared machine are noisy:
quote the medians and say so.
"""

import argparse
import pathlib
import re
import statistics
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

import stage as ref  # noqa: E402  (the scipy model, written from the spec)


def scipy_ms(runs: int) -> float:
    st = ref.Stage()
    integ = ref.Integrator("RK45", 1e-6, 1e-8)
    for _ in range(3):
        ref.simulate(st, integ)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        ref.simulate(st, integ)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def mudpen_us(binary: pathlib.Path, engine: str, count: int) -> float:
    out = subprocess.run(
        [str(binary), "1e-6", str(count), "-", engine],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    m = re.search(r"([0-9.]+) us/stage", out)
    if not m:
        raise SystemExit(f"unexpected profile_stage output: {out!r}")
    return float(m.group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--runs", type=int, default=50, help="scipy stages per round")
    ap.add_argument("--count", type=int, default=20000, help="mudpen stages per round")
    ap.add_argument(
        "--binary",
        type=pathlib.Path,
        default=ROOT / "target" / "release" / "examples" / "profile_stage",
    )
    a = ap.parse_args()
    rows = []
    for r in range(a.rounds):
        s = scipy_ms(a.runs)
        n = mudpen_us(a.binary, "native", a.count)
        d = mudpen_us(a.binary, "diffsol", a.count)
        rows.append((s, n, d))
        print(
            f"round {r + 1}: scipy RK45 {s:.3f} ms, native {n:.2f} us ({s * 1e3 / n:.0f}x), "
            f"diffsol {d:.2f} us ({s * 1e3 / d:.0f}x)",
            flush=True,
        )
    s = statistics.median(x[0] for x in rows)
    n = statistics.median(x[1] for x in rows)
    d = statistics.median(x[2] for x in rows)
    print(
        f"medians over {a.rounds} rounds: scipy RK45 {s:.3f} ms; native {n:.2f} us "
        f"({s * 1e3 / n:.0f}x scipy); diffsol {d:.2f} us ({s * 1e3 / d:.0f}x scipy)"
    )


if __name__ == "__main__":
    main()
