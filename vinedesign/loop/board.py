"""The board as the closed loop drives it: one live job at a time, between cycles.

The loop sends the next run (``grow MM``) and the next wrinkle (``wrinkle TAPE``) as the board's
live commands (:mod:`vinedesign.controller`, the same ones ``vinedesign drive`` uses), follows
each job's events to its end and hands every event to its listeners (the run log, and on the
simulated table the world). Between two jobs the board is idle in its safe state: every servo at
standby and the motor off, so a replan that takes longer only makes the robot wait, never leaves
it mid-cycle. The firmware enforces the wrinkle spacing itself and refuses a wrinkle too soon
(error 29) whatever the host sends.

:class:`LinkBoard` talks to a real or simulated board over a :class:`~vinedesign.controller.link.Link`.
:class:`ModelBoard` is an in-process stand-in with the firmware's own feed arithmetic (its
``vine_config`` module: encoder counts rounded to the nearest, the tape's advance, the spacing
rule), for Monte Carlo runs that cannot wait for a real-time board; it is labelled as such
wherever its figures appear.
"""

from __future__ import annotations

import time
from typing import Any, Callable

from vinedesign.controller.config import firmware_checks
from vinedesign.controller.link import DeviceError, LinkError
from vinedesign.errors import InputError

#: How often the host pings a board while a job runs (s): the firmware stops a job whose host
#: has been silent for its ``link_timeout_ms``.
PING_S = 0.2


class _Board:
    """What both boards share: the applied configuration's tapes and grow limit."""

    applied: dict[str, Any]

    @property
    def tapes(self) -> list[str]:
        return list(self.applied.get("tapes", {}))

    @property
    def max_grow_mm(self) -> float:
        return float(self.applied["max_grow_step_mm"])


class LinkBoard(_Board):
    """A board behind a link: live jobs, followed to their end (``job_limit_s`` per job)."""

    kind = "board"

    def __init__(self, link, job_limit_s: float = 600.0):
        self.link = link
        self.job_limit_s = float(job_limit_s)
        self.listeners: list[Callable[[dict], None]] = []
        self._events: list[dict] = []
        link.on_event = self._events.append
        self.info = link.hello()
        try:
            self.applied = link.request("values", {"doc": "config"})["apply"]
        except DeviceError as e:
            raise DeviceError(e.code, f"{e.msg}: the board has no configuration; push one first "
                                      f"(vinedesign config --out DIR && vinedesign push DIR --port PORT)") from None

    def _dispatch(self) -> list[dict]:
        out = []
        while self._events:
            ev = self._events.pop(0)
            out.append(ev)
            for f in self.listeners:
                f(ev)
        return out

    def _job(self, kind: str, args: dict) -> dict:
        self._dispatch()
        self.link.request(kind, args)
        deadline = time.monotonic() + self.job_limit_s
        try:
            while time.monotonic() < deadline:
                self.link.poll_events(PING_S)
                for ev in self._dispatch():
                    if ev.get("ev") == "fault":
                        raise DeviceError(int(ev.get("code", 0)), str(ev.get("msg", "")))
                    if ev.get("ev") == "done":
                        return ev
                self.link.request("ping")
        except KeyboardInterrupt:
            self.link.request("stop")
            raise
        self.link.request("stop")
        raise LinkError(f"the board did not finish '{kind}' within {self.job_limit_s:g} s; stopped it")

    def grow(self, mm: float) -> dict:
        """Feed ``mm`` of tube (one job); returns the ``done`` event."""
        return self._job("grow", {"mm": float(mm)})

    def wrinkle(self, tape: str) -> dict:
        """One whole wrinkle cycle on ``tape`` (compensate, induce, bond, retract, advance)."""
        return self._job("wrinkle", {"side": tape} if tape in ("left", "right") else {"tape": tape})

    def stop(self) -> None:
        try:
            self.link.request("stop")
        except (DeviceError, LinkError):
            pass


class ModelBoard(_Board):
    """An in-process board: the firmware's feed arithmetic without its real-time motor (SIMULATED).

    ``applied`` is the configuration as the firmware applies it
    (:func:`vinedesign.controller.config.validate`). Each job emits the events the firmware
    emits for a live job (``step`` then ``done``, with ``grown_mm`` as whole encoder counts).
    """

    kind = "model"

    def __init__(self, applied: dict[str, Any]):
        self.applied = applied
        self.fw = firmware_checks()
        self.listeners: list[Callable[[dict], None]] = []
        self.count = 0
        self.wrinkle_count: int | None = None
        self.wrinkle_tape: str | None = None
        self.wrinkles = 0

    def _emit(self, ev: dict) -> None:
        for f in self.listeners:
            f(dict(ev))

    def _since_mm(self) -> float | None:
        if self.wrinkle_count is None:
            return None
        return (self.count - self.wrinkle_count) * self.applied["mm_per_count"]

    def grow(self, mm: float) -> dict:
        lim = self.max_grow_mm
        if not 0 < mm <= lim:
            raise DeviceError(30, f"mm = {mm!r}: valid 0 < mm <= limits.max_grow_step_mm = {lim:g}")
        counts = self.fw.mm_to_counts(mm, self.applied["mm_per_count"])
        self._emit({"ev": "step", "op": "grow", "arg": counts, "source": "live", "step": 0, "steps": 1,
                    "grown_mm": 0.0, "wrinkles": 0})
        self.count += counts
        done = {"ev": "done", "source": "live", "step": 1, "steps": 1,
                "grown_mm": counts * self.applied["mm_per_count"], "wrinkles": 0}
        self._emit(done)
        return done

    def wrinkle(self, tape: str) -> dict:
        if tape not in self.applied["tapes"]:
            raise DeviceError(7, f"side = {tape!r}: not a tape of the configuration")
        since = self._since_mm()
        spacing = self.fw.spacing_after(self.applied, self.wrinkle_tape)
        if since is not None and since < spacing - self.applied["mm_per_count"]:
            raise DeviceError(29, f"{since:.1f} mm fed since the last wrinkle, "
                                  f"{self.fw.spacing_rule(self.applied, self.wrinkle_tape)}; "
                                  f"grow at least {spacing - since:.1f} mm more")
        self._emit({"ev": "step", "op": "wrinkle", "arg": tape, "source": "live", "step": 0, "steps": 1,
                    "grown_mm": 0.0, "wrinkles": 0})
        counts = self.applied["advance_counts"][tape]
        self.wrinkle_count = self.count
        self.wrinkle_tape = tape
        self.count += counts
        self.wrinkles += 1
        done = {"ev": "done", "source": "live", "step": 1, "steps": 1,
                "grown_mm": counts * self.applied["mm_per_count"], "wrinkles": 1}
        self._emit(done)
        return done

    def stop(self) -> None:
        pass


def check_board_design(info: dict, design_hash: str, config_crc: int | None) -> None:
    """Refuse a board configured for another design (or with another configuration of it)."""
    got = info.get("design_hash")
    if got != design_hash:
        raise InputError(f"board design_hash = {got!r}: the board is configured for another design than this one "
                         f"({design_hash}); valid: push this design's configuration first "
                         f"(vinedesign config DESIGN --out DIR && vinedesign push DIR --port PORT)")
    if config_crc is not None and info.get("config_crc") != config_crc:
        have = info.get("config_crc")
        raise InputError(f"board config_crc = {'none' if have is None else format(have, '08x')}: differs from this "
                         f"design's controller.json ({config_crc:08x}; another calibration or pin map?); valid: push "
                         f"the configuration made with the same --calibration and --set values")
