"""Where the daemon finds its UWB board: a URI parsed into a typed link description.

    serial:///dev/ttyACM0?baud=921600   the ST-LINK virtual COM port (baud defaults to 921600);
    /dev/uwbswarm-board                 a plain device path means the same (the udev symlink)
    can://can0?node=3                   python-can; options interface= (socketcan), fd=0|1,
                                        bitrate=, data_bitrate=, node= (default: the drone's id)
    can:///dev/ttyACM1?interface=slcan  any python-can channel, here an SLCAN adapter
    emulated:///tmp/run/2               node index 2 of an emulated run (hil scheduler); its
    emulated://out/run/node-2?link=can  serial pty by default, its SLCAN pty with link=can

Parsing checks only the text; nothing is opened. An emulated URI names a node of a run that
may not have started yet, so its pty path is read when the daemon connects (`resolve()`).
Every problem is a BoardUriError whose message names the part of the URI that is wrong.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal
from urllib.parse import parse_qsl, unquote

DEFAULT_BAUD = 921600  # the board's UART rate (hardware.md, protocol/SPEC.md link budget)
# The native firmware node takes --index up to 31 (firmware/ports/native/native_port.c).
MAX_EMULATED_INDEX = 31
MAX_NODE_ID = 31  # node ids are 5 bits in CAN identifiers and 0..31 in the config (protocol spec)
# A Linux network interface name is at most 15 characters (IFNAMSIZ - 1).
_NETDEV_NAME = re.compile(r"[A-Za-z0-9_.:-]{1,15}")

URI_FORMS = ("serial:///dev/ttyACM0?baud=921600", "can://can0?node=3", "emulated://RUN_DIR/NODE_INDEX")


class BoardUriError(ValueError):
    """A board URI that cannot be used; the message says which part and why."""


@dataclass(frozen=True)
class SerialBoardUri:
    """A serial device (or pty) carrying COBS frames."""

    path: str
    baud: int = DEFAULT_BAUD

    def describe(self) -> str:
        return f"serial {self.path} at {self.baud} baud"


@dataclass(frozen=True)
class CanBoardUri:
    """A python-can bus; `node_id` is the board's id, which every CAN identifier carries."""

    channel: str
    node_id: int
    interface: str = "socketcan"
    fd: bool = True
    bitrate: int | None = None
    data_bitrate: int | None = None

    def describe(self) -> str:
        kind = "CAN FD" if self.fd else "classic CAN"
        return f"{kind} {self.interface}:{self.channel}, board node {self.node_id}"


@dataclass(frozen=True)
class EmulatedBoardUri:
    """One native firmware node of an emulated run (uwbswarm_hil.scheduler).

    The node writes the paths of its two ptys, one line each, to <run_dir>/node-<index>/serial
    (COBS frames) and <run_dir>/node-<index>/can (SLCAN text): see open_pty() and
    uwbs_native_start() in firmware/ports/native/native_port.c.
    """

    run_dir: Path
    node_index: int
    link: Literal["serial", "can"] = "serial"
    node_id: int | None = None  # needed for link=can only: the id in the board's CAN identifiers

    @property
    def pty_record(self) -> Path:
        return self.run_dir / f"node-{self.node_index}" / self.link

    def describe(self) -> str:
        return f"emulated node {self.node_index} of {self.run_dir} ({self.link} pty)"

    def resolve(self) -> SerialBoardUri | CanBoardUri:
        """The link to open now: the pty the node recorded. Raises BoardUriError when the node
        has not written it (not started, or another run directory)."""
        record = self.pty_record
        try:
            text = record.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise BoardUriError(f"emulated node {self.node_index}: {record} does not exist: the run has not "
                                "started that node yet, or the run directory or index is wrong") from None
        except (OSError, UnicodeDecodeError) as error:
            raise BoardUriError(f"emulated node {self.node_index}: cannot read {record}: {error}") from None
        pty = text.strip()
        if not pty:
            raise BoardUriError(f"emulated node {self.node_index}: {record} is empty (the node is still "
                                "starting)")
        if self.link == "serial":
            return SerialBoardUri(path=pty)
        if self.node_id is None:
            raise BoardUriError("an emulated link=can needs the board's node id (node= or the drone's "
                                "node_id)")
        # The native port's SLCAN speaks classic CAN only (T frames of up to 8 bytes).
        return CanBoardUri(channel=pty, node_id=self.node_id, interface="slcan", fd=False)


BoardUri = SerialBoardUri | CanBoardUri | EmulatedBoardUri


def _did_you_mean(word: str, choices: list[str] | tuple[str, ...]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _options(query: str, allowed: tuple[str, ...], scheme: str) -> dict[str, str]:
    options: dict[str, str] = {}
    if not query:
        return options
    try:
        pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=True)
    except ValueError:
        raise BoardUriError(f"options {query!r} are not name=value pairs joined by '&'") from None
    for name, value in pairs:
        if name not in allowed:
            known = ", ".join(allowed) if allowed else "none"
            raise BoardUriError(f"unknown option {name!r} for {scheme}:{_did_you_mean(name, allowed)}; "
                                f"{scheme} takes {known}")
        if name in options:
            raise BoardUriError(f"option {name!r} is given twice")
        if value == "":
            raise BoardUriError(f"option {name!r} has no value")
        options[name] = value
    return options


def _int_option(options: dict[str, str], name: str, low: int, high: int) -> int | None:
    if name not in options:
        return None
    text = options[name]
    if not re.fullmatch(r"[0-9]+", text):
        raise BoardUriError(f"option {name}={text!r} is not a whole number")
    value = int(text)
    if not low <= value <= high:
        raise BoardUriError(f"option {name}={value} is outside {low}..{high}")
    return value


def _bool_option(options: dict[str, str], name: str) -> bool | None:
    if name not in options:
        return None
    if options[name] not in ("0", "1"):
        raise BoardUriError(f"option {name}={options[name]!r} must be 0 or 1")
    return options[name] == "1"


def _split(text: str, prefix: str) -> tuple[str, str]:
    rest = text[len(prefix):]
    path, _, query = rest.partition("?")
    return unquote(path), query


def _parse_serial(text: str) -> SerialBoardUri:
    if text.startswith("serial://"):
        path, query = _split(text, "serial://")
    else:
        path, query = _split(text, "serial:")
    if not path.startswith("/"):
        raise BoardUriError(f"serial device {path!r} must be an absolute path such as /dev/ttyACM0 "
                            "(serial:///dev/ttyACM0)")
    options = _options(query, ("baud",), "serial")
    # 1200 baud up to the 12 Mbit/s of USB full speed: anything else is a typo.
    baud = _int_option(options, "baud", 1200, 12_000_000)
    return SerialBoardUri(path=path, baud=DEFAULT_BAUD if baud is None else baud)


def _can_interfaces() -> tuple[str, ...]:
    import can.interfaces

    return tuple(sorted(can.interfaces.VALID_INTERFACES))


def _parse_can(text: str, node_id: int | None) -> CanBoardUri:
    channel, query = _split(text, "can://")
    if not channel:
        raise BoardUriError("can:// needs a channel, for example can://can0")
    options = _options(query, ("node", "interface", "fd", "bitrate", "data_bitrate"), "can")
    interface = options.get("interface", "socketcan")
    interfaces = _can_interfaces()
    if interface not in interfaces:
        raise BoardUriError(f"interface={interface!r} is not a python-can interface"
                            f"{_did_you_mean(interface, interfaces)}; known: {', '.join(interfaces)}")
    node = _int_option(options, "node", 0, MAX_NODE_ID)
    if node is None:
        node = node_id
    if node is None:
        raise BoardUriError("can:// needs the board's node id: add ?node=N (0..31)")
    if node_id is not None and node != node_id:
        raise BoardUriError(f"node={node} is not this drone's node_id {node_id}: the board's CAN "
                            "identifiers carry its node id, which is the drone's")
    fd = _bool_option(options, "fd")
    if interface == "slcan":
        # python-can's slcan interface sends classic frames only.
        if fd:
            raise BoardUriError("fd=1 is not possible with interface=slcan (SLCAN carries classic CAN)")
        fd = False
    elif fd is None:
        fd = True  # the reference HAT is the MCP2518FD (hardware.md); fd=0 for an MCP2515
    bitrate = _int_option(options, "bitrate", 10_000, 1_000_000)  # ISO 11898: at most 1 Mbit/s
    data_bitrate = _int_option(options, "data_bitrate", 10_000, 12_000_000)
    if interface == "socketcan":
        if bitrate is not None or data_bitrate is not None:
            raise BoardUriError("socketcan takes its bit rates from the interface, not the URI: "
                                f"`ip link set {channel} up type can bitrate 1000000 dbitrate 4000000 fd on` "
                                "(hardware.md); remove bitrate/data_bitrate")
        if not _NETDEV_NAME.fullmatch(channel):
            raise BoardUriError(f"socketcan channel {channel!r} is not a network interface name such as can0")
    if data_bitrate is not None and not fd:
        raise BoardUriError("data_bitrate is the CAN FD data phase; it needs fd=1")
    return CanBoardUri(channel=channel, node_id=node, interface=interface, fd=fd, bitrate=bitrate,
                       data_bitrate=data_bitrate)


def _parse_emulated(text: str, node_id: int | None, base_dir: Path | None) -> EmulatedBoardUri:
    path, query = _split(text, "emulated://")
    options = _options(query, ("link", "node"), "emulated")
    head, _, last = path.rstrip("/").rpartition("/")
    match = re.fullmatch(r"(?:node-)?([0-9]+)", last)
    if not head or match is None:
        raise BoardUriError(f"emulated URI {text!r} must end in the node index: emulated://RUN_DIR/INDEX "
                            "(for example emulated:///tmp/run/2)")
    index = int(match.group(1))
    if index > MAX_EMULATED_INDEX:
        raise BoardUriError(f"emulated node index {index} is outside 0..{MAX_EMULATED_INDEX}")
    link = options.get("link", "serial")
    if link not in ("serial", "can"):
        raise BoardUriError(f"link={link!r} must be serial or can{_did_you_mean(link, ('serial', 'can'))}")
    node = _int_option(options, "node", 0, MAX_NODE_ID)
    if node is not None and node_id is not None and node != node_id:
        raise BoardUriError(f"node={node} is not this drone's node_id {node_id}")
    run_dir = Path(head)
    if not run_dir.is_absolute():
        run_dir = (base_dir or Path.cwd()) / run_dir
    return EmulatedBoardUri(run_dir=run_dir, node_index=index, link="can" if link == "can" else "serial",
                            node_id=node if node is not None else node_id)


def parse_board_uri(text: str, *, node_id: int | None = None, base_dir: Path | None = None) -> BoardUri:
    """Parse a board URI. `node_id` (the drone's) is the default of can's node= and must agree
    with it; `base_dir` anchors a relative emulated run directory (default: the working directory)."""
    if not isinstance(text, str) or not text.strip():
        raise BoardUriError(f"empty board URI; use one of {', '.join(URI_FORMS)}")
    if text != text.strip():
        raise BoardUriError("the board URI has spaces at its start or end")
    if text.startswith("/"):
        if "?" in text:
            raise BoardUriError("a plain device path takes no options; use serial:///dev/ttyACM0?baud=N")
        return SerialBoardUri(path=text)
    scheme, colon, _ = text.partition(":")
    if not colon or not re.fullmatch(r"[A-Za-z][A-Za-z0-9+.-]*", scheme):
        raise BoardUriError(f"{text!r} is not a board URI; use one of {', '.join(URI_FORMS)} "
                            "or a device path such as /dev/ttyACM0")
    if scheme == "serial":
        return _parse_serial(text)
    if scheme == "can":
        if not text.startswith("can://"):
            raise BoardUriError("write can://CHANNEL, for example can://can0")
        return _parse_can(text, node_id)
    if scheme == "emulated":
        if not text.startswith("emulated://"):
            raise BoardUriError("write emulated://RUN_DIR/INDEX, for example emulated:///tmp/run/2")
        return _parse_emulated(text, node_id, base_dir)
    schemes = ("serial", "can", "emulated")
    raise BoardUriError(f"unknown scheme {scheme!r}{_did_you_mean(scheme, schemes)}; "
                        f"the board link is one of {', '.join(URI_FORMS)}")
