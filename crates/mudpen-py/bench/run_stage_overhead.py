"""Overhead of one Python ``mudpen.run_stage`` call against the Rust call, in-process.

    python crates/mudpen-py/bench/run_stage_overhead.py [--repeats 200]

For each scenario it times, interleaved round by round so machine load hits all alike:
  rust       mudpen_core::stage::run_stage(spec), timed in Rust (no Python involved);
  rust+files run_stage and StageFiles::render (the bytes `mudpen run` writes), timed in Rust;
  python     mudpen.run_stage(scenario): worker thread, GIL release, rendering, the bytes to
             Python, and the numpy/JSON views (summary, trajectory, events);
and prints the medians and python - rust. Wall-clock medians on a shared machine are noisy: quote
them with the machine's load.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import mudpen
from mudpen import _mudpen

ROOT = Path(__file__).resolve().parents[3]


def scenarios():
    base = mudpen.Scenario.from_toml(ROOT / "examples/paper-baseline.toml")
    yield "paper-baseline (1 ms output grid)", base
    d = base.to_dict()
    d["solver"]["output_interval_s"] = "none"
    yield "paper-baseline, events only", mudpen.Scenario.from_dict(d)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()
    for label, sc in scenarios():
        mudpen.run_stage(sc)  # warm-up
        rust, rust_files, py = [], [], []
        for _ in range(args.repeats):
            rust += _mudpen._time_rust_run_stage(sc, 1, False)
            rust_files += _mudpen._time_rust_run_stage(sc, 1, True)
            t0 = time.perf_counter()
            r = mudpen.run_stage(sc)
            py.append(time.perf_counter() - t0)
        rows = len(r.trajectory["t_s"])
        m_rust, m_files, m_py = (statistics.median(x) * 1e3 for x in (rust, rust_files, py))
        print(
            f"{label}: {rows} trajectory rows, {args.repeats} repeats, medians: "
            f"rust {m_rust:.3f} ms, rust+files {m_files:.3f} ms, python {m_py:.3f} ms; "
            f"overhead python - rust = {m_py - m_rust:.3f} ms ({m_py / m_rust:.2f}x), "
            f"python - rust+files = {m_py - m_files:.3f} ms"
        )


if __name__ == "__main__":
    main()
