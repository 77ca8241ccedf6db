"""The journal of a sweep: one JSON object per line, one line per finished run, appended as
each run ends and flushed to disk (``fsync``) before the next is recorded. It is the sweep's
only source of truth: ``runs.csv`` and the tables are rebuilt from it, and a rerun reads it to
skip the runs already done.

Loss-free by construction:

- a record is written with a single ``write`` of one whole line on a file opened for
  appending, then ``fsync``-ed, so a run is either fully in the journal or not at all;
- a process killed in the middle of that write (``kill -9``, a power cut) can leave at most a
  torn last line without its newline; reading ignores it and the next writer cuts it off
  before appending, so that run is simply done again;
- one writer at a time: the sweep holds an exclusive lock (``flock``) on ``DIR/.lock``;
  workers (threads, processes, Dask) return records, only the coordinator appends them.

A run is keyed by every input (see :func:`run_key`); when a key occurs more than once (a
failed run that was retried) the last record wins.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import math
import os
from typing import Any, Iterable, Iterator, Mapping, Optional, Sequence

__all__ = [
    "Journal",
    "JournalLockedError",
    "RUNS_CSV",
    "JOURNAL",
    "run_key",
    "flatten_record",
    "write_runs_csv",
    "atomic_write_text",
]

#: File names inside a sweep's output folder.
JOURNAL = "runs.jsonl"
RUNS_CSV = "runs.csv"
LOCK = ".lock"

#: Version of the record layout (written in every record).
SCHEMA = 1


class JournalLockedError(OSError):
    """Another sweep is writing to the same output folder."""


def _well_formed(rec: Any) -> bool:
    """Whether a parsed line is a record the tables can use: a dict with a string ``key``;
    if ``ok``, with its summary (a run's with ``ego`` and ``leader``). A line edited by hand
    or written by another program is skipped like a torn one (that run is done again)."""
    if not isinstance(rec, dict) or not isinstance(rec.get("key"), str):
        return False
    if rec.get("status") != "ok":
        return True
    summary = rec.get("summary")
    if not isinstance(summary, dict):
        return False
    if rec.get("kind") == "bound":
        return True
    return isinstance(summary.get("ego"), dict) and isinstance(summary.get("leader"), dict)


def _canonical(x: Any) -> Any:
    """Numbers as floats (so that 5 and 5.0 key alike), recursively."""
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, Mapping):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canonical(v) for v in x]
    return str(x)


def run_key(inputs: Mapping[str, Any]) -> str:
    """A stable key of a run from all its inputs: the first 16 hex digits of the SHA-1 of
    their canonical JSON (keys sorted, numbers as floats)."""
    text = json.dumps(_canonical(inputs), sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha1(text.encode("utf-8")).hexdigest()[:16]


def json_safe(x: Any) -> Any:
    """Non-finite floats become None (strict JSON); numpy scalars become Python numbers."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):  # numpy scalar
        try:
            x = x.item()
        except (TypeError, ValueError):
            return str(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _fsync_dir(path: str) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_text(path: str, text: str) -> None:
    """Writes a whole file so that readers see the old one or the new one, never a part."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(os.path.dirname(os.path.abspath(path)))


class Journal:
    """The journal of one output folder.

    ``Journal(dir)`` only reads; :meth:`open_for_append` takes the folder's lock, cuts off a
    torn last line and makes :meth:`append` available. Use as a context manager to release
    the lock.
    """

    def __init__(self, directory: str, name: str = JOURNAL) -> None:
        self.directory = os.fspath(directory)
        self.path = os.path.join(self.directory, name)
        self._fd: Optional[int] = None
        self._lock_fd: Optional[int] = None

    # -- reading ---------------------------------------------------------------------------

    def _lines(self) -> Iterator[bytes]:
        try:
            with open(self.path, "rb") as f:
                data = f.read()
        except FileNotFoundError:
            return
        lines = data.split(b"\n")
        # The part after the last newline is a torn line (or empty): never a record.
        for line in lines[:-1]:
            if line.strip():
                yield line

    def records(self) -> list[dict]:
        """Every complete record in file order (lines that are not valid JSON are skipped)."""
        out = []
        for line in self._lines():
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if _well_formed(rec):
                out.append(rec)
        return out

    def latest(self) -> dict[str, dict]:
        """The last record of each key (a retried run's last outcome), in the order of those
        records in the journal."""
        out: dict[str, dict] = {}
        for rec in self.records():
            out.pop(rec["key"], None)
            out[rec["key"]] = rec
        return out

    # -- writing ---------------------------------------------------------------------------

    def open_for_append(self) -> "Journal":
        """Opens the journal for appending: creates its folder, takes its lock (one writer at a
        time), opens the file and drops a torn last line; returns self."""
        os.makedirs(self.directory, exist_ok=True)
        self._lock_fd = os.open(os.path.join(self.directory, LOCK), os.O_RDWR | os.O_CREAT, 0o644)
        try:
            import fcntl

            fcntl.flock(self._lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover (not POSIX): no lock
            pass
        except OSError as e:
            os.close(self._lock_fd)
            self._lock_fd = None
            if e.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise JournalLockedError(
                    errno.EAGAIN, "another sweep is writing to this folder", self.directory
                ) from None
            raise
        created = not os.path.exists(self.path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        if created:
            _fsync_dir(self.directory)
        self._cut_torn_tail()
        return self

    def _cut_torn_tail(self) -> None:
        """Drops a last line without its newline (a write cut short by a kill)."""
        assert self._fd is not None, "the journal is open"
        size = os.fstat(self._fd).st_size
        if size == 0:
            return
        with open(self.path, "rb") as f:
            f.seek(max(0, size - 1))
            if f.read(1) == b"\n":
                return
            # Find the last newline; keep everything up to and including it.
            pos, keep = size, 0
            chunk = 1 << 16
            while pos > 0:
                start = max(0, pos - chunk)
                f.seek(start)
                buf = f.read(pos - start)
                i = buf.rfind(b"\n")
                if i >= 0:
                    keep = start + i + 1
                    break
                pos = start
        os.ftruncate(self._fd, keep)
        os.fsync(self._fd)

    def append(self, record: Mapping[str, Any]) -> None:
        """Appends one record as one line and waits until it is on disk."""
        if self._fd is None:
            raise RuntimeError("journal not open for appending")
        rec = dict(record)
        rec.setdefault("schema", SCHEMA)
        line = (json.dumps(json_safe(rec), allow_nan=False, separators=(",", ":")) + "\n").encode("utf-8")
        view = memoryview(line)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        os.fsync(self._fd)

    def close(self) -> None:
        """Closes the journal file and releases its lock."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # releases the flock
            self._lock_fd = None

    def __enter__(self) -> "Journal":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# -- runs.csv ------------------------------------------------------------------------------

#: The first columns of runs.csv, in this order (the inputs, then the outcome).
INPUT_COLUMNS = (
    "vehicle",
    "cycle",
    "road",
    "planner",
    "horizon_s",
    "slope_prediction",
    "start_s",
    "end_s",
    "dt_s",
    "preset",
    "w1",
    "w2",
    "w3",
    "d_min",
    "d_max",
    "d_init",
    "time_headway",
)
OUTCOME_COLUMNS = ("agent", "key", "status", "error")
TAIL_COLUMNS = ("wall_s", "cpu_s", "finished_at", "host", "worker", "ecotraj_version")


def _flatten(prefix: str, d: Mapping[str, Any], out: dict) -> None:
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            _flatten(f"{name}_", v, out)
        elif isinstance(v, (list, tuple)):
            out[name] = json.dumps(v)
        else:
            out[name] = v


def flatten_record(rec: Mapping[str, Any]) -> dict:
    """One runs.csv row of a journal record: the inputs, the outcome, ``ego_*`` and
    ``leader_*`` metrics (``ego_solve_ms_mean``, ...), ``window_*``, ``settings_*`` (what the
    run actually used), and where and when it ran."""
    row: dict[str, Any] = {}
    inputs = rec.get("inputs", {})
    for k in INPUT_COLUMNS:
        row[k] = inputs.get(k)
    for k, v in inputs.items():
        if k not in row:
            row[f"input_{k}"] = v
    row["agent"] = rec.get("agent")
    row["key"] = rec.get("key")
    row["status"] = rec.get("status")
    row["error"] = rec.get("error")
    summary = rec.get("summary") or {}
    for part in ("ego", "leader"):
        if isinstance(summary.get(part), Mapping):
            _flatten(f"{part}_", summary[part], row)
    if "window_s" in summary:
        row["window_start_s"], row["window_end_s"] = summary["window_s"]
    for k in ("dt_s", "stages"):
        if k in summary:
            row[f"run_{k}"] = summary[k]
    if isinstance(summary.get("settings"), Mapping):
        _flatten("settings_", summary["settings"], row)
    if isinstance(rec.get("bound"), Mapping):
        _flatten("bound_", rec["bound"], row)
    for name, score in (rec.get("scores") or {}).items():  # score_<scorer>_<figure>
        for k in ("fuel_ml", "l_per_100km", "leader_l_per_100km", "saving_vs_leader_pct", "flagged_steps", "error"):
            if k in score:
                row[f"score_{name}_{k}"] = score[k]
    for k in TAIL_COLUMNS:
        row[k] = rec.get(k)
    return row


def _cell(x: Any) -> Any:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x) if math.isfinite(x) else ""
    return x


def write_runs_csv(path: str, records: Iterable[Mapping[str, Any]]) -> int:
    """Writes runs.csv (atomically) from journal records; returns the number of rows."""
    rows = [flatten_record(r) for r in records]
    columns: list[str] = list(INPUT_COLUMNS) + list(OUTCOME_COLUMNS)
    extra: list[str] = []
    for row in rows:
        for k in row:
            if k not in columns and k not in extra and k not in TAIL_COLUMNS:
                extra.append(k)
    columns += extra + list(TAIL_COLUMNS)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_cell(row.get(c)) for c in columns])
    atomic_write_text(path, buf.getvalue())
    return len(rows)


def read_runs_csv(path: str) -> list[dict]:
    """runs.csv back as a list of dicts of strings (for checks and scripts)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))

