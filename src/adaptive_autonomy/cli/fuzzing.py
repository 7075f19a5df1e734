"""The fuzz targets of the file readers, shared by the short hypothesis run in the tests
and the coverage-guided one (``make fuzz``, fuzz/readers.py). Each writes the bytes it is
given to a file and reads it the way the CLI would; a reader must either succeed or
raise a :class:`~adaptive_autonomy.errors.AdaptiveAutonomyError` (one clear line, exit
2), never anything else."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path


def samples_csv(folder: Path, data: bytes) -> None:
    """``aa infer``'s CSV reader."""
    from ..samples_io import read_samples

    path = folder / "samples.csv"
    path.write_bytes(data)
    read_samples(path)


def study_csv(folder: Path, data: bytes) -> None:
    """``aa analyze``'s readers: the same bytes as trials.csv and as samples.csv."""
    from ..study.analysis import read_samples, read_trials

    path = folder / "study.csv"
    path.write_bytes(data)
    read_trials(path)
    read_samples(path)


def study_toml(folder: Path, data: bytes) -> None:
    """``aa experiment --config``'s loader."""
    from ..trials.config import load_config

    path = folder / "study.toml"
    path.write_bytes(data)
    load_config(path)


def bag(folder: Path, data: bytes) -> None:
    """``aa replay``'s and ``aa infer``'s bag reader, on an MCAP file."""
    from ..transport.record import read_messages

    path = folder / "fuzz.mcap"
    path.write_bytes(data)
    for _ in read_messages(path):
        pass


TARGETS: dict[str, Callable[[Path, bytes], None]] = {
    "csv": samples_csv,
    "study": study_csv,
    "toml": study_toml,
    "bag": bag,
}


def seeds(target: str, folder: Path) -> list[bytes]:
    """Well-formed inputs of a target, for a fuzzer to start from."""
    if target == "csv":
        from ..samples_io import SAMPLE_COLUMNS

        row = "0.0,0,0,1.5,1,0,0,0,0.4,-0.5,1.0,0.92388,0,0,0.38268"
        return [(",".join(SAMPLE_COLUMNS) + "\n" + row + "\n" + row.replace("0.0", "0.01", 1))
                .encode()]  # fmt: skip
    if target == "study":
        from ..trials.meter import SAMPLE_COLUMNS as STUDY_SAMPLES
        from ..trials.meter import TRIAL_COLUMNS

        trial = {c: "" for c in TRIAL_COLUMNS}
        trial.update(variant="thesis", subject="1", trial="1", condition="1I", distractor="1",
                     mode="I", success="1", completion_time_s="3.2")  # fmt: skip
        sample = "thesis,1,1,1I,0.5,0.9,0.1,0.05,1"
        return [
            (",".join(TRIAL_COLUMNS) + "\n" + ",".join(trial.values()) + "\n").encode(),
            (",".join(STUDY_SAMPLES) + "\n" + sample + "\n").encode(),
        ]
    if target == "toml":
        return [
            b"[study]\nseed = 3\nsubjects = 2\nbell_range_s = [0.6, 2.0]\n"
            b"[latency]\nmean_s = 0.1\n[faults]\nloss = 0.1\n[inference]\nwindow_s = 0.3\n"
            b"[population]\nreaction_s = [0.3, 0.5]\nglance_s = 0.3\n"
        ]
    from ..geometry import Pose
    from ..transport import topics
    from ..transport.record import BagRecorder

    path = folder / "seed-bag"
    with BagRecorder(path) as bag:
        for k in range(30):
            bag.pose(topics.HEAD, k / 90, Pose((0.0, 0.0, 1.5)))
            bag.pose(topics.PROXY, k / 90, Pose((0.4, -0.5, 1.0)))
    return [(path / "seed-bag.mcap").read_bytes()]
