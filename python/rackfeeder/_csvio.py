"""Shared reading of the project's CSV files (logs, telemetry)."""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path


def read_table(path: Path, error: type[Exception]) -> tuple[list[str], Iterator[list[str]]]:
    """The header (stripped names) and the data rows of a CSV file; blank lines and lines
    starting with ``#`` are skipped. An empty file raises ``error``."""
    with path.open(newline="") as fh:
        lines = [line for line in fh if line.strip() and not line.lstrip().startswith("#")]
    rows = csv.reader(lines)
    try:
        header = [h.strip() for h in next(rows)]
    except StopIteration:
        raise error(f"{path}: empty file (no header)") from None
    return header, rows
