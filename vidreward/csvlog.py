"""One CSV logger for every stage (reward-model training, RL): a row per call, columns added as they appear."""

from __future__ import annotations

import csv
from pathlib import Path


class CSVLog:
    """Appends rows to ``path``. With ``resume`` it keeps the rows written so far (those with ``step`` at most
    ``keep_until`` when given: a run resumed from an earlier checkpoint drops the rows after it); without, it
    starts the file afresh. A metric that appears later (losses once updates start) adds a column."""

    def __init__(self, path: Path, resume: bool, keep_until: int | None = None):
        self.path, self.fields = Path(path), None
        if resume and self.path.exists():
            with self.path.open() as f:
                reader = csv.DictReader(f)
                self.fields, rows = reader.fieldnames, list(reader)
            if keep_until is not None:
                self._rewrite([r for r in rows if int(float(r["step"])) <= keep_until])
        elif self.path.exists():
            self.path.unlink()

    def _rewrite(self, rows: list[dict]) -> None:
        with self.path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.fields)
            w.writeheader()
            w.writerows(rows)

    def write(self, row: dict) -> None:
        new = [k for k in row if k not in (self.fields or [])]
        if new:
            old = []
            if self.fields is not None:
                with self.path.open() as f:
                    old = list(csv.DictReader(f))
            self.fields = [*(self.fields or []), *new]
            self._rewrite(old)
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.fields, restval="").writerow(row)
