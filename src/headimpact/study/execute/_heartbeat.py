"""Per-run heartbeat files and the stop request, in the study's checkpoint directory.

Wherever a run executes (this process, a local worker, a node of a cluster
that shares the output directory), it writes ``checkpoints/<run>.heartbeat.json``
about once a second: the session, the process (host, pid), the attempt, the
cycle, the simulated time and the step count. The study's process draws its
progress bars from these files. Ctrl-C writes ``checkpoints/STOP`` naming the
session; every run of that session stops at its next output interval and
checkpoints its last segment end (:mod:`~headimpact.study.execute._cycle`).
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

__all__ = ["Heartbeat", "Interrupted", "heartbeat_path", "read_heartbeat", "request_stop",
           "clear_session"]  # fmt: skip

#: Seconds between heartbeat writes (and stop checks) of one run.
BEAT_EVERY_S = 1.0
_STOP = "STOP"


class Interrupted(Exception):  # noqa: N818 (a request, not an error)
    """The study's process asked its runs to stop (Ctrl-C)."""


def heartbeat_path(out: str | Path, key: str) -> Path:
    """``out/checkpoints/<key>.heartbeat.json``."""
    return Path(out) / "checkpoints" / f"{key}.heartbeat.json"


def read_heartbeat(out: str | Path, key: str) -> dict | None:
    """The run's last heartbeat, or None (none yet, or being replaced)."""
    try:
        return json.loads(heartbeat_path(out, key).read_text())
    except (OSError, ValueError):
        return None


def request_stop(out: str | Path, session: str) -> None:
    """Ask every run of ``session`` to stop at its next output interval."""
    path = Path(out) / "checkpoints" / _STOP
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(session)


def clear_session(out: str | Path) -> None:
    """Remove the stop request and heartbeats of earlier sessions (a new session starts)."""
    folder = Path(out) / "checkpoints"
    (folder / _STOP).unlink(missing_ok=True)
    for p in folder.glob("*.heartbeat.json"):
        p.unlink(missing_ok=True)


class Heartbeat:
    """A run's progress (``update``, ``finish``) written as heartbeats.

    Raises :class:`Interrupted` from ``update`` once the session's stop is requested;
    ``stopped_before_start`` says whether it was requested before the run began (the
    run then builds no solver).

    Parameters
    ----------
    out, key, session : str
        Output directory, run key and study session.
    n_cycles : int
    """

    def __init__(self, out, key: str, session: str, n_cycles: int) -> None:
        self._path = heartbeat_path(out, key)
        self._stop = Path(out) / "checkpoints" / _STOP
        self._session = session
        prev = read_heartbeat(out, key)
        same = prev is not None and prev.get("session") == session
        #: 1 + the number of earlier attempts of this run in this session (dead workers)
        self.attempt = int(prev.get("attempt", 1)) + 1 if same else 1
        self._state = {
            "session": session,
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "attempt": self.attempt,
            "n_cycles": n_cycles,
            "cycle": 0,
            "t_s": 0.0,
            "steps": 0,
            "status": "running",
        }
        self._last = 0.0
        self._write()
        self.stopped_before_start = self.stop_requested()

    def stop_requested(self) -> bool:
        """True once Ctrl-C asked this session's runs to stop."""
        try:
            return self._stop.read_text() == self._session
        except OSError:
            return False

    def update(self, t_s: float, steps: int | None = None, cycle: int | None = None) -> None:
        """Simulated time ``t_s`` reached after ``steps`` steps in ``cycle``; stops if asked to.

        A new cycle (1-based) is written at once, else at most every ``BEAT_EVERY_S``.
        """
        now = time.monotonic()
        new_cycle = cycle is not None and cycle != self._state["cycle"]
        if new_cycle:
            self._state["cycle"] = cycle
        elif now - self._last < BEAT_EVERY_S:
            return
        self._state.update(t_s=float(t_s), steps=int(steps or 0))
        self._write()
        if self.stop_requested():
            raise Interrupted

    def refined(self, refinement: dict) -> None:
        """A diverged cycle is being rerun with a halved step: say so at once.

        ``refinement`` (``cycle``, ``t_s``, ``dt_s``, ``where``) is appended to the
        heartbeat's ``refinements``, so the study's bar and anyone watching the
        heartbeat see the rerun now, not only in ``summary.json`` at the end.
        """
        self._state.setdefault("refinements", []).append(dict(refinement))
        self._write()

    def finish(self, status: str) -> None:
        """The run ended with ``status``."""
        self._state["status"] = status
        self._write()

    def _write(self) -> None:
        self._last = time.monotonic()
        self._state["wall"] = time.time()
        tmp = self._path.with_name(f"{self._path.name}.{os.getpid()}.tmp")
        try:
            self._path.parent.mkdir(parents=True, exist_ok=True)
            tmp.write_text(json.dumps(self._state))
            os.replace(tmp, self._path)
        except OSError:  # a heartbeat is a courtesy: never fail a run on it
            pass
