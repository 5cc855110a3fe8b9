"""The learners' CSV logs (``metrics.csv``, ``es.csv``, ``apg.csv``, ``progress.csv``,
``imitation.csv``): one header, rows appended as they come, and on ``--resume`` the file
cut back, atomically, to the rows the resumed checkpoint covers; and :func:`per_seed`,
how a row per seed is printed on one progress line."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Callable, Iterable, Sequence


class CsvLog:
    def __init__(self, path: Path, fields: Sequence[str]):
        self.path, self.fields = Path(path), tuple(fields)

    def start(self, resume: bool = False, keep: Callable[[dict], bool] | None = None) -> "CsvLog":
        """A new run: the header alone. A resumed one: the rows already written for
        which ``keep(row)`` holds (all, without ``keep``); rows written after the
        checkpoint a killed run resumes from are dropped, so none appears twice. The rows
        kept are ``self.kept`` (as strings, ``csv.DictReader``'s)."""
        rows = []
        if resume and self.path.is_file():
            with self.path.open(newline="") as f:
                rows = [r for r in csv.DictReader(f) if keep is None or keep(r)]
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        with tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, self.fields)
            w.writeheader()
            w.writerows(rows)
        os.replace(tmp, self.path)
        self.kept = rows
        return self

    def append(self, rows: Iterable[dict]) -> None:
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, self.fields).writerows(rows)


def per_seed(rows, key, fmt="{:.3f}"):
    """One seed's value of ``key``, or every seed's in brackets (a progress line)."""
    v = [fmt.format(r[key]) for r in rows]
    return v[0] if len(v) == 1 else "[" + " ".join(v) + "]"
