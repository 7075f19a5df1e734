"""Benchmark of ``aa infer`` end to end on a large samples file: the fast CSV engine
(pyarrow reads, polars writes; also with pyarrow's writer, ``AA_CSV=pyarrow``) against
the careful pure-Python reader and writer (``AA_IO=python``, the reader of before) in
the same run, Parquet in and out, and each run's peak memory. Each run is its
own process (``aa infer``), timed from outside. Writes docs/performance.md.

    .venv/bin/python benchmarks/bench_io.py [--rows 2000000] [--no-write]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_inference import machine, write_block

#: The process's own peak resident memory [bytes]: VmHWM, which starts afresh at exec
#: (ru_maxrss does not: a child of a big parent reports at least the parent's size).
PEAK = (
    "def _peak():\n"
    "    for line in open('/proc/self/status'):\n"
    "        if line.startswith('VmHWM:'):\n"
    "            return int(line.split()[1]) * 1024\n"
)
#: Runs ``aa`` in this process and prints its peak resident memory [bytes] last.
RUN = PEAK + (
    "import sys\nfrom adaptive_autonomy.cli import main\nrc = main(sys.argv[1:])\n"
    "print(_peak(), file=sys.stderr)\nsys.exit(rc)\n"
)
IMPORT_ONLY = PEAK + (
    "import sys\nimport adaptive_autonomy.cli, adaptive_autonomy.batch, "
    "adaptive_autonomy.samples_io, adaptive_autonomy.infer_io, adaptive_autonomy.batch_chunks, "
    "pyarrow.csv, pyarrow.parquet\n"
    "print(_peak(), file=sys.stderr)\n"
)


def make_samples(n: int, folder: Path) -> tuple[Path, Path, int]:
    from adaptive_autonomy.samples_io import SampleArrays, write_samples
    from adaptive_autonomy.synthetic import synthetic_session

    # A recorded-looking session: the synthetic operator's minute, repeated with its
    # clock running on, plus a little noise so that no two rows are alike.
    s = synthetic_session(seed=3, focused_s=30.0, distracted_s=30.0)
    one = s.samples.to_matrix()
    reps = -(-n // len(one))
    m = np.tile(one, (reps, 1))[:n]
    m[:, 0] = np.arange(n) / 90.0
    m[:, 1:] += np.random.default_rng(4).normal(0.0, 1e-4, size=(n, 14))
    arrays = SampleArrays.from_matrix(np.ascontiguousarray(m))
    csv, pq = folder / "samples.csv", folder / "samples.parquet"
    write_samples(csv, arrays)
    write_samples(pq, arrays)
    return csv, pq, int(m.nbytes)


def run(args: list[str], env: dict[str, str] | None = None) -> tuple[float, int]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", RUN, *args], capture_output=True, text=True,
                         env=env, check=False)  # fmt: skip
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"aa {' '.join(args)} failed: {out.stderr}")
    return wall, int(out.stderr.strip().splitlines()[-1])


def parquet_read_rate(pq: Path, rows: int) -> float:
    from adaptive_autonomy.samples_io import read_samples

    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        read_samples(pq)
        best = min(best, time.perf_counter() - t0)
    return rows / best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, default=2_000_000, help="samples in the file")
    ap.add_argument("--no-write", action="store_true", help="do not update docs/performance.md")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        csv, pq, array_bytes = make_samples(a.rows, folder)
        size = csv.stat().st_size
        base = subprocess.run([sys.executable, "-c", IMPORT_ONLY], capture_output=True,
                              text=True, check=True)  # fmt: skip
        base_rss = int(base.stderr.strip().splitlines()[-1])
        common = ["infer"]  # the default engine: compiled when numba is there
        run([*common, str(pq), "-o", str(folder / "warm.parquet")])  # numba's cache, warm
        old_env = dict(os.environ, AA_IO="python")
        # The fixed cost of each command (imports, compiled kernels, pools): the same
        # command on a 1,000-row file; what a run needs above it grows with the data.
        (folder / "small").mkdir()
        s_csv, s_pq, _ = make_samples(1000, folder / "small")
        fixed = ["infer", "--engine", "compiled"]
        _, f_old = run([*common, str(s_csv), "-o", str(folder / "s_old.csv")], old_env)
        _, f_csv = run([*fixed, str(s_csv), "-o", str(folder / "s_new.csv")])
        _, f_pq = run([*fixed, str(s_pq), "-o", str(folder / "s.parquet")])
        t_old, m_old = run([*common, str(csv), "-o", str(folder / "e_old.csv")], old_env)
        # Before this work: also the attention pass in Python (the compiled engine
        # compiled only the thesis's part).
        t_before, _ = run(["infer", "--engine", "numpy", str(csv), "-o",
                           str(folder / "e_before.csv")], old_env)  # fmt: skip
        t_new, m_new = run([*common, str(csv), "-o", str(folder / "e_new.csv")])
        # The CSV written by pyarrow's writer instead of polars' (the engine of before).
        t_pa, _ = run([*common, str(csv), "-o", str(folder / "e_pa.csv")],
                      dict(os.environ, AA_CSV="pyarrow"))  # fmt: skip
        t_pq, m_pq = run([*common, str(pq), "-o", str(folder / "e.parquet")])
        rate = parquet_read_rate(pq, a.rows)
    mb = f"CSV {size / 1e6:.0f} MB, arrays {array_bytes / 1e6:.0f} MB"
    rows = [
        (f"samples file: {a.rows} rows", mb, "", ""),
        ("baseline: aa infer CSV -> CSV, careful reader and writer (AA_IO=python)",
         f"{t_old:.2f} s ({a.rows / t_old / 1e3:.0f}k rows/s)", "", ""),
        ("before: careful IO and the attention pass in Python (AA_IO=python, --engine numpy)",
         f"{t_before:.2f} s ({a.rows / t_before / 1e3:.0f}k rows/s)", "", ""),
        ("aa infer CSV -> CSV, pyarrow's reader, polars' writer (the default)",
         f"{t_new:.2f} s ({a.rows / t_new / 1e3:.0f}k rows/s)", "", ""),
        ("aa infer CSV -> CSV, pyarrow's writer (AA_CSV=pyarrow)",
         f"{t_pa:.2f} s ({a.rows / t_pa / 1e3:.0f}k rows/s)", "", ""),
        ("CSV end to end, speed-up over the baseline", f"{t_old / t_new:.1f}x", "≥ 10x",
         "met" if t_old / t_new >= 10 else "NOT met"),
        ("CSV end to end, speed-up over before", f"{t_before / t_new:.1f}x", "", ""),
        ("aa infer Parquet -> Parquet", f"{t_pq:.2f} s", "", ""),
        ("Parquet read (read_samples), best of 3", f"{rate / 1e6:.1f} M rows/s", "≥ 2 M rows/s",
         "met" if rate >= 2e6 else "NOT met"),
        ("peak memory of the imports alone", f"{base_rss / 1e6:.0f} MB", "", ""),
        ("peak memory, whole process: careful CSV / fast CSV / Parquet",
         f"{m_old / 1e6:.0f} / {m_new / 1e6:.0f} / {m_pq / 1e6:.0f} MB", "", ""),
        ("the same commands on a 1,000-row file (their fixed cost)",
         f"{f_old / 1e6:.0f} / {f_csv / 1e6:.0f} / {f_pq / 1e6:.0f} MB", "", ""),
        ("peak memory above the fixed cost, careful CSV", f"{(m_old - f_old) / 1e6:.0f} MB", "",
         ""),
        ("peak memory above the fixed cost, CSV -> CSV / the arrays",
         f"{(m_new - f_csv) / 1e6:.0f} MB = {(m_new - f_csv) / array_bytes:.1f}x", "≤ 2x",
         "met" if (m_new - f_csv) <= 2 * array_bytes else "NOT met"),
        ("peak memory above the fixed cost, Parquet -> Parquet / the arrays",
         f"{(m_pq - f_pq) / 1e6:.0f} MB = {(m_pq - f_pq) / array_bytes:.1f}x", "≤ 2x",
         "met" if (m_pq - f_pq) <= 2 * array_bytes else "NOT met"),
    ]  # fmt: skip
    for r in rows:
        print(" | ".join(r))
    if not a.no_write:
        write_block(
            "bench_io",
            f"Measured on {machine()}, by `python benchmarks/bench_io.py --rows {a.rows}`; "
            "each figure is one `aa infer` process (the default engine, numba's cache warm), "
            "timed from outside.",
            rows,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
