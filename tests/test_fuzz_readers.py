"""The file readers under fuzzed input (the short run; ``make fuzz`` runs the same
targets coverage-guided with atheris): every input is read or refused with one clear
error, never a traceback. Plus the bad files of the reliability audit, by name, through
the CLI: one line on stderr and the documented exit code (3 for data, 2 for a
configuration)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adaptive_autonomy.cli.fuzzing import TARGETS
from adaptive_autonomy.errors import AdaptiveAutonomyError

AA = Path(sys.executable).with_name("aa")

CSV = (
    b"t,head_x,head_y,head_z,head_qw,head_qx,head_qy,head_qz,"
    b"proxy_x,proxy_y,proxy_z,proxy_qw,proxy_qx,proxy_qy,proxy_qz\n"
    b"0.0,0,0,1.5,1,0,0,0,0.4,-0.5,1.0,0.92388,0,0,0.38268\n"
    b"0.011,0,0,1.5,1,0,0,0,0.41,-0.5,1.0,0.92388,0,0,0.38268\n"
)
TOML = (
    b"[study]\nseed = 3\nsubjects = 2\nbell_range_s = [0.6, 2.0]\n[latency]\nmean_s = 0.1\n"
    b"[population]\nreaction_s = [0.3, 0.5]\nglance_s = 0.3\n"
)


def _bag_bytes(tmp: Path) -> bytes:
    pytest.importorskip("mcap")
    from adaptive_autonomy.geometry import Pose
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.record import BagRecorder

    path = tmp / "seed"
    with BagRecorder(path) as bag:
        for k in range(200):
            t = k / 90
            bag.pose(topics.HEAD, t, Pose((0.0, 0.0, 1.5)))
            bag.pose(topics.PROXY, t, Pose((0.4, -0.5 + 0.001 * k, 1.0)))
            bag.value(topics.USER_ALPHA, t, 0.9)
    return (path / "seed.mcap").read_bytes()


def _mutated(seed: bytes) -> st.SearchStrategy[bytes]:
    """The seed cut, with bytes zeroed or flipped, or with bytes inserted; or any bytes."""

    def cut(n: int) -> bytes:
        return seed[: n % (len(seed) + 1)]

    def flip(at: int, bit: int) -> bytes:
        b = bytearray(seed)
        b[at % len(b)] ^= 1 << bit
        return bytes(b)

    def zero(at: int, n: int) -> bytes:
        b = bytearray(seed)
        i = at % len(b)
        b[i : i + n] = bytes(len(b[i : i + n]))
        return bytes(b)

    def insert(at: int, extra: bytes) -> bytes:
        i = at % (len(seed) + 1)
        return seed[:i] + extra + seed[i:]

    n = st.integers(0, 1 << 20)
    return st.one_of(
        st.builds(cut, n),
        st.builds(flip, n, st.integers(0, 7)),
        st.builds(zero, n, st.integers(1, 64)),
        st.builds(insert, n, st.binary(max_size=40)),
        st.binary(max_size=300),
    )


def _check(target: str, folder: Path, data: bytes) -> None:
    try:
        TARGETS[target](folder, data)
    except AdaptiveAutonomyError:
        pass  # a clear error


FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))


@FUZZ
@given(data=_mutated(CSV))
def test_the_samples_csv_reader_never_crashes(tmp_path_factory, data):
    _check("csv", tmp_path_factory.mktemp("f"), data)


@FUZZ
@given(data=_mutated(CSV))
def test_the_study_csv_readers_never_crash(tmp_path_factory, data):
    _check("study", tmp_path_factory.mktemp("f"), data)


@FUZZ
@given(data=_mutated(TOML))
def test_the_study_toml_loader_never_crashes(tmp_path_factory, data):
    _check("toml", tmp_path_factory.mktemp("f"), data)


def test_the_bag_reader_never_crashes_on_cut_flipped_or_zeroed_bags(tmp_path_factory):
    seed = _bag_bytes(tmp_path_factory.mktemp("seed"))

    @FUZZ
    @given(data=_mutated(seed))
    def run(data):
        _check("bag", tmp_path_factory.mktemp("f"), data)

    run()


# -- the audit's bad files, through the CLI ---------------------------------------------


def _aa(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(AA), *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    ("name", "data", "command", "says", "code"),
    [
        ("bad.csv", b"t,head_x\n1,\xff\xfe\n", "infer", "not UTF-8", 3),
        ("big.csv", CSV[:200] + b"x" * 140_000 + b"\n", "infer", "malformed CSV", 3),
        ("t1.toml", b"study = 5\n", "experiment", "[study] must be a table", 2),
        ("t2.toml", b'[latency]\nmean_s = "fast"\n', "experiment", "mean_s must be a number", 2),
        ("t3.toml", b"[study]\nbell_range_s = 5\n", "experiment", "bell_range_s must be a list", 2),
        ("t4.toml", b"[study]\nseed = \xff\n", "experiment", "not UTF-8", 2),
    ],
)
def test_each_bad_file_is_one_clear_line_and_its_exit_code(
    tmp_path, name, data, command, says, code
):
    """Data that cannot be read exits 3; a configuration that is wrong, 2."""
    path = tmp_path / name
    path.write_bytes(data)
    if command == "infer":
        out = _aa("infer", str(path), "-o", str(tmp_path / "out.csv"))
    else:
        out = _aa("experiment", "--config", str(path), "--out", str(tmp_path / "o"))
    assert out.returncode == code, out.stderr
    assert "Traceback" not in out.stderr and says in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_text_in_a_numeric_column_of_trials_csv_is_named(tmp_path):
    from adaptive_autonomy.study.runner import TRIAL_COLUMNS

    folder = tmp_path / "results"
    folder.mkdir()
    row = {c: "" for c in TRIAL_COLUMNS}
    row.update(variant="thesis", subject="1", trial="1", condition="0D", distractor="0",
               mode="D", success="1", completion_time_s="fast")  # fmt: skip
    (folder / "trials.csv").write_text(
        ",".join(TRIAL_COLUMNS) + "\n" + ",".join(row[c] for c in TRIAL_COLUMNS) + "\n"
    )
    out = _aa("analyze", str(folder), "--no-figures")
    assert out.returncode == 3 and "Traceback" not in out.stderr
    assert "line 2" in out.stderr and "completion_time_s" in out.stderr, out.stderr


def test_an_empty_study_toml_says_it_runs_the_defaults(tmp_path):
    from adaptive_autonomy.trials.config import StudyConfig, load_config

    path = tmp_path / "empty.toml"
    path.write_bytes(b"")
    assert load_config(path) == StudyConfig()
    # The CLI says so before it starts (stopped here after its first line).
    proc = subprocess.Popen(
        [str(AA), "experiment", "--config", str(path), "--out", str(tmp_path / "o")],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
    finally:
        proc.kill()
        proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
    assert "sets nothing but the defaults" in first and "6 subjects x 20 trials" in first
