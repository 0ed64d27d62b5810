"""The sweep's directory: one record per case, a summary log, a table, a lock.

Layout of ``DIR``::

    DIR/records/<key>.json   one per finished case (ok or failed), written atomically
    DIR/summary.jsonl        one line per case finished, appended (a log, not the truth)
    DIR/results.csv          all records as a table, rebuilt from the records at the end
    DIR/.lock                held (flock) by the one sweep writing DIR

What survives a kill (SIGKILL, power loss) and why:

* a record is written to ``records/.<key>.json.<pid>.tmp``, flushed, fsynced and renamed
  over ``records/<key>.json`` (``os.replace`` is atomic on POSIX), then the directory
  is fsynced: a record either exists whole or not at all. A leftover ``.tmp`` file is
  deleted by the next sweep on the directory;
* the summary is appended one line at a time (write, flush, fsync); a kill can tear
  only its last line, which readers skip and the next sweep truncates before appending;
* the table is derived: it is rebuilt from the records when a sweep ends, so a kill
  while writing it (it is written atomically too) loses nothing.

Records are the truth: resuming skips a case whose record parses and re-hashes to its
file name (:func:`valid_record`), recomputes it otherwise.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
from typing import Any

from .. import schema
from .grid import SCENE_FIELDS, case_key

__all__ = ["Store", "read_summary", "valid_record", "write_atomic", "plain"]

#: The result keys of a level (``Threshold.as_dict()``) first in the table, in this order.
RESULT_COLUMNS = (
    "model",
    "Q_cr_ml_min",
    "Q_cr",
    "Umax_cr",
    "cauchy_cr",
    "w_cr_over_R",
    "drag_cr",
    "seconds",
    "iterations",
)


def plain(value: Any) -> Any:
    """``value`` as JSON-ready plain data: numpy scalars to Python, non-finite to None."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        try:
            value = value.item()  # numpy scalar or 0-d array
        except (TypeError, ValueError):
            return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


def _fsync_dir(path: str) -> None:
    with contextlib.suppress(OSError):  # not every platform lets a directory be opened
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` so that ``path`` is either the old or the new file.

    A temporary file in the same directory (same filesystem, so the rename is atomic),
    flushed and fsynced, then ``os.replace`` and an fsync of the directory.
    """
    d, name = os.path.split(os.path.abspath(path))
    tmp = os.path.join(d, f".{name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(d)


def valid_record(path: str) -> dict | None:
    """The record in ``path`` if it parses and re-hashes to its file name, else None."""
    try:
        with open(path, encoding="utf-8") as f:
            rec = json.load(f)
        key = case_key(rec["scene"], rec["level"], rec["settings"], rec["version"], rec.get("task"))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    stem = os.path.basename(path)[: -len(".json")]
    if key != stem or rec.get("key") != key or rec.get("status") not in ("ok", "failed"):
        return None
    return rec


def read_summary(path: str) -> list[dict]:
    """The lines of a ``summary.jsonl``; a torn (unparsable) line is skipped."""
    out = []
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            for line in f:
                try:
                    item = json.loads(line)
                except ValueError:
                    continue
                if isinstance(item, dict):
                    out.append(item)
    except FileNotFoundError:
        pass
    return out


class Store:
    """A sweep directory, locked for the duration of a ``with`` block.

    Parameters
    ----------
    out : str
        The directory (created if missing).
    """

    def __init__(self, out: str | os.PathLike) -> None:
        self.out = os.path.abspath(os.fspath(out))
        self.records = os.path.join(self.out, "records")
        self.summary = os.path.join(self.out, "summary.jsonl")
        self.table = os.path.join(self.out, "results.csv")
        self._lock = None

    # --- lifetime ---------------------------------------------------------------

    def __enter__(self) -> Store:
        try:
            os.makedirs(self.records, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"out = {self.out!r} cannot be created: {exc.strerror}") from None
        self._lock = open(os.path.join(self.out, ".lock"), "a+")
        try:
            import fcntl

            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no flock (Windows): one sweep per directory is then on you
            pass
        except OSError:
            self._lock.close()
            self._lock = None
            raise ValueError(
                f"out = {self.out!r} is in use by another running sweep (its .lock is held)"
            ) from None
        self._clean()
        return self

    def __exit__(self, *exc) -> None:
        if self._lock is not None:
            self._lock.close()  # releases the flock
            self._lock = None

    def _clean(self) -> None:
        """Delete temporary files of killed sweeps; cut a torn last line of the summary."""
        for name in os.listdir(self.records):
            if name.startswith(".") and name.endswith(".tmp"):
                with contextlib.suppress(OSError):
                    os.unlink(os.path.join(self.records, name))
        for name in os.listdir(self.out):
            if name.startswith(".results.csv.") and name.endswith(".tmp"):
                with contextlib.suppress(OSError):
                    os.unlink(os.path.join(self.out, name))
        try:
            with open(self.summary, "rb+") as f:
                data = f.read()
                if data and not data.endswith(b"\n"):
                    f.truncate(data.rfind(b"\n") + 1)
                    f.flush()
                    os.fsync(f.fileno())
        except FileNotFoundError:
            pass

    # --- records ----------------------------------------------------------------

    def path(self, key: str) -> str:
        return os.path.join(self.records, f"{key}.json")

    def existing(self, key: str) -> dict | None:
        """The valid record of ``key``, or None (missing, torn or not re-hashing)."""
        p = self.path(key)
        return valid_record(p) if os.path.exists(p) else None

    def write(self, record: dict) -> None:
        """Store one finished case: its record (atomically), then a summary line."""
        record = plain(record)
        text = json.dumps(record, indent=1, allow_nan=False) + "\n"
        write_atomic(self.path(record["key"]), text)
        res = record.get("result") or {}
        err = record.get("error") or {}
        line = {
            "key": record["key"],
            "level": record["level"],
            "status": record["status"],
            "Q_cr_ml_min": res.get("Q_cr_ml_min"),
            "error": err.get("type"),
            "attempts": record.get("attempts"),
            "seconds": record.get("seconds"),
            "finished": record.get("finished"),
        }
        with open(self.summary, "a", encoding="utf-8") as f:
            f.write(json.dumps(line, allow_nan=False) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def all_records(self) -> tuple[list[dict], int]:
        """Every valid record of the directory, sorted by key, and the count of invalid."""
        recs, bad = [], 0
        for name in sorted(os.listdir(self.records)):
            if name.startswith(".") or not name.endswith(".json"):
                continue
            rec = valid_record(os.path.join(self.records, name))
            if rec is None:
                bad += 1
            else:
                recs.append(rec)
        return recs, bad

    # --- the table --------------------------------------------------------------

    def write_table(self) -> tuple[str, int, int]:
        """Write ``results.csv`` from all records: (path, rows, invalid records skipped).

        Columns: ``key, status, level, version``; the lab inputs, every column of the
        grid (:data:`skfsi.schema.COLUMNS`) with the scene's value (an input the row left
        unset, e.g. ``delta``, computed from the SI scene); the SI scene (``R`` ...
        ``gap``) less the fields whose lab and SI names and values coincide (``nu``,
        ``mu``, ``rho``); the level's results (``model``, ``Q_cr_ml_min``, ... then any
        other result key, sorted); ``warnings`` (joined by `` | ``), ``error_type``,
        ``error_message``, ``attempts``, ``settings`` (JSON). Floats are written with
        ``repr``: they read back exactly. Rows are ordered by the lab inputs in the
        columns' order (a grid varied monotonically reads in its own order), then the
        level, then the key: the same table whatever order the cases finished in.
        """
        recs, bad = self.all_records()
        inputs = [c.flag for c in schema.COLUMNS]
        extra: set[str] = set()
        for r in recs:
            inputs += [k for k in r.get("inputs", {}) if k not in inputs]
            extra |= set(r.get("result") or {}) - set(RESULT_COLUMNS) - {"level", "warnings"}

        def order(r: dict) -> tuple:
            given = r.get("inputs", {})
            values = tuple(
                (0, 0.0, "") if given.get(k) is None
                else (1, float(given[k]), "") if isinstance(given[k], (int, float))
                else (2, 0.0, str(given[k]))
                for k in inputs
            )  # fmt: skip
            return values, r["level"], r["key"]

        recs.sort(key=order)
        si_columns = [k for k in SCENE_FIELDS if k not in inputs]
        header = (
            ["key", "status", "level", "version"]
            + inputs
            + si_columns
            + list(RESULT_COLUMNS)
            + sorted(extra)
            + ["warnings", "error_type", "error_message", "attempts", "settings"]
        )
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for r in recs:
            res = r.get("result") or {}
            err = r.get("error") or {}
            given = r.get("inputs", {})
            lab = _scene_lab(r["scene"])
            row = {
                "key": r["key"],
                "status": r["status"],
                "level": r["level"],
                "version": r["version"],
                **{k: given.get(k) if given.get(k) is not None else lab.get(k) for k in inputs},
                **{k: r["scene"].get(k) for k in si_columns},
                **{k: res.get(k) for k in list(RESULT_COLUMNS) + sorted(extra)},
                "warnings": " | ".join(r.get("warnings") or []),
                "error_type": err.get("type"),
                "error_message": err.get("message"),
                "attempts": r.get("attempts"),
                "settings": json.dumps(r.get("settings", {}), sort_keys=True),
            }
            w.writerow(["" if row[k] is None else _cell(row[k]) for k in header])
        write_atomic(self.table, buf.getvalue())
        return self.table, len(recs), bad


def _scene_lab(si: dict) -> dict:
    """The lab value of every column, from a record's SI scene ({} if it does not parse)."""
    try:
        return schema.lab_from_si({k: si.get(k) for k in SCENE_FIELDS})
    except (TypeError, KeyError, ZeroDivisionError):
        return {}


def _cell(v: Any) -> str:
    return repr(v) if isinstance(v, float) else str(v)
