"""Reading text files that a person or another program wrote: every problem becomes a
:class:`~adaptive_autonomy.errors.DataFormatError` that names the file's line, never a
traceback (docs/recording.md, "Bad files")."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path

from .errors import DataFormatError

#: The longest CSV field read, [characters] (the csv module's own limit): a number is a
#: few dozen; anything longer is not this project's data.
MAX_FIELD = 131072


def read_text(path: str | Path) -> str:
    """The file's text, decoded as UTF-8 (a byte-order mark is dropped).

    Raises:
        DataFormatError: for bytes that are not UTF-8, with the line they are on.
        FileNotFoundError, IsADirectoryError, PermissionError: as ``open`` raises them.
    """
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise DataFormatError(
            f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})", line=line
        ) from None


def csv_rows(text: str) -> Iterator[list[str]]:
    """The rows of CSV text; a malformed row (a field over :data:`MAX_FIELD` characters,
    a NUL byte) raises DataFormatError with its line."""
    reader = csv.reader(io.StringIO(text, newline=""))
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise DataFormatError(f"malformed CSV: {exc}", line=reader.line_num) from None
        yield row


def csv_dicts(text: str) -> tuple[list[str], Iterator[tuple[int, dict[str, str]]]]:
    """(header, rows as (line number, dict)) of CSV text with a header row; a row with
    fewer fields than the header gets "" for the rest, one with more raises."""
    rows = csv_rows(text)
    header = next(rows, None)
    if header is None:
        return [], iter(())
    names = [h.strip() for h in header]

    def gen() -> Iterator[tuple[int, dict[str, str]]]:
        for line, row in enumerate(rows, start=2):
            if not row:
                continue
            if len(row) > len(names):
                raise DataFormatError(f"expected {len(names)} fields, found {len(row)}", line=line)
            yield line, dict(zip(names, row + [""] * (len(names) - len(row)), strict=True))

    return names, gen()
