"""What a long-running daemon shows: a table on a terminal, structured lines under systemd.

Lines are logfmt (`key=value`, values with spaces quoted), one per event and one status line
whenever the state changes or every STATUS_EVERY_S, so `journalctl -u uwbswarm-host` reads as a
story and a log shipper can parse it. The table redraws in place at most once a second.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, TextIO

STATUS_EVERY_S = 10.0
TABLE_EVERY_S = 1.0
_STATE_KEYS = ("board", "fc_link", "mode", "armed", "phase", "watchdog", "position_ok")


def _value(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.2f}"
    if isinstance(v, list | tuple):
        return ",".join(_value(x) for x in v)
    text = str(v)
    return f'"{text}"' if (" " in text or "=" in text or not text) else text


def logfmt(fields: Mapping[str, Any]) -> str:
    return " ".join(f"{k}={_value(v)}" for k, v in fields.items())


class StatusPrinter:
    def __init__(self, stream: TextIO, mode: str = "lines") -> None:
        if mode not in ("table", "lines", "off"):
            raise ValueError(f"status mode must be table, lines or off, got {mode!r}")
        self.stream = stream
        self.mode = mode
        self._last_state: tuple[Any, ...] | None = None
        self._next_status_s = float("-inf")
        self._table_lines = 0

    def event(self, now_s: float, level: str, text: str) -> None:
        if self.mode == "off":
            return
        self._clear_table()
        self.stream.write(logfmt({"t": f"{now_s:.3f}", "level": level, "msg": text}) + "\n")
        self.stream.flush()

    def status(self, now_s: float, status: Mapping[str, Any]) -> None:
        if self.mode == "off":
            return
        state = tuple(status.get(k) for k in _STATE_KEYS)
        if self.mode == "lines":
            if state != self._last_state or now_s >= self._next_status_s:
                self._last_state = state
                self._next_status_s = now_s + STATUS_EVERY_S
                self.stream.write(logfmt({"t": f"{now_s:.3f}", "level": "info", "msg": "status", **status})
                                  + "\n")
                self.stream.flush()
            return
        if now_s < self._next_status_s:
            return
        self._next_status_s = now_s + TABLE_EVERY_S
        self._clear_table()
        rows = [f"uwbswarm host  node {status.get('node_id')}  t={now_s:9.1f} s"]
        rows += [f"  {k:<16}{_value(v)}" for k, v in status.items() if k != "node_id"]
        self.stream.write("\n".join(rows) + "\n")
        self.stream.flush()
        self._table_lines = len(rows)

    def _clear_table(self) -> None:
        if self.mode == "table" and self._table_lines:
            self.stream.write(f"\x1b[{self._table_lines}F\x1b[J")
            self._table_lines = 0
