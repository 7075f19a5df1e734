"""Coverage-guided fuzzing of the file readers (atheris, extra ``[fuzz]``): the samples
CSV reader, the study's trials.csv / samples.csv readers, the study TOML loader and the
bag reader. Any exception but the package's own clear errors is a finding.

    make fuzz                                   # each target for FUZZ_SECONDS (60)
    .venv/bin/python fuzz/readers.py csv -max_total_time=60   # one target

The same targets run briefly under hypothesis in ``make test``
(tests/test_fuzz_readers.py); this is the longer, coverage-guided run.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import atheris

with atheris.instrument_imports():
    # The readers themselves, and the libraries they read with, are instrumented.
    import mcap.stream_reader  # noqa: F401

    import adaptive_autonomy.samples_io
    import adaptive_autonomy.study.analysis
    import adaptive_autonomy.textfiles
    import adaptive_autonomy.transport.record
    import adaptive_autonomy.trials.config  # noqa: F401
    from adaptive_autonomy.cli.fuzzing import TARGETS, seeds
    from adaptive_autonomy.errors import AdaptiveAutonomyError

DIR = Path(tempfile.mkdtemp(prefix="aa-fuzz-"))


def main() -> None:
    name = sys.argv.pop(1) if len(sys.argv) > 1 and sys.argv[1] in TARGETS else "csv"
    target = TARGETS[name]
    # A corpus that starts from well-formed files (libFuzzer grows it in place).
    corpus = DIR / f"corpus-{name}"
    corpus.mkdir()
    for i, seed in enumerate(seeds(name, DIR)):
        (corpus / f"seed{i}").write_bytes(seed)
    sys.argv.append(str(corpus))

    def one(data: bytes) -> None:
        try:
            target(DIR, data)
        except AdaptiveAutonomyError:
            pass  # a clear error: what bad input should get

    atheris.Setup(sys.argv, one)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
