"""Board link URIs: the three schemes, their options and defaults, every error naming its part,
and an emulated URI resolved against the ptys a real native node recorded."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from uwbswarm.daemon.board_uri import (
    BoardUriError,
    CanBoardUri,
    EmulatedBoardUri,
    SerialBoardUri,
    parse_board_uri,
)

REPO = Path(__file__).resolve().parents[3]


# ------------------------------------------------------------------ serial


@pytest.mark.parametrize("text, path, baud", [
    ("serial:///dev/ttyACM0?baud=921600", "/dev/ttyACM0", 921600),
    ("serial:///dev/ttyACM0", "/dev/ttyACM0", 921600),
    ("serial:///dev/ttyACM1?baud=115200", "/dev/ttyACM1", 115200),
    ("serial:/dev/uwbswarm-board", "/dev/uwbswarm-board", 921600),
    ("/dev/uwbswarm-board", "/dev/uwbswarm-board", 921600),
])
def test_serial_forms(text: str, path: str, baud: int) -> None:
    assert parse_board_uri(text) == SerialBoardUri(path=path, baud=baud)


@pytest.mark.parametrize("text, words", [
    ("serial:///dev/ttyACM0?baud=fast", ["baud", "whole number"]),
    ("serial:///dev/ttyACM0?baud=0", ["baud=0", "outside"]),
    ("serial:///dev/ttyACM0?bud=9600", ["unknown option 'bud'", "did you mean 'baud'"]),
    ("serial:///dev/ttyACM0?baud=9600&baud=115200", ["'baud' is given twice"]),
    ("serial:///dev/ttyACM0?baud=", ["'baud' has no value"]),
    ("serial://ttyACM0", ["absolute path"]),
    ("/dev/ttyACM0?baud=9600", ["plain device path takes no options"]),
])
def test_serial_errors(text: str, words: list[str]) -> None:
    with pytest.raises(BoardUriError) as caught:
        parse_board_uri(text)
    for word in words:
        assert word in str(caught.value), (text, str(caught.value))


# ------------------------------------------------------------------ CAN


def test_can_defaults_and_node_from_the_drone() -> None:
    assert parse_board_uri("can://can0?node=3") == CanBoardUri(channel="can0", node_id=3)
    uri = parse_board_uri("can://can0", node_id=7)
    assert uri == CanBoardUri(channel="can0", node_id=7, interface="socketcan", fd=True)
    assert parse_board_uri("can://can0?fd=0", node_id=7) == CanBoardUri("can0", 7, fd=False)


def test_can_other_interfaces() -> None:
    # an SLCAN adapter on a serial device: classic CAN only, so fd defaults to off
    uri = parse_board_uri("can:///dev/ttyACM1?interface=slcan&node=2")
    assert uri == CanBoardUri(channel="/dev/ttyACM1", node_id=2, interface="slcan", fd=False)
    uri = parse_board_uri("can://PCAN_USBBUS1?interface=pcan&bitrate=1000000&data_bitrate=4000000", node_id=1)
    assert uri == CanBoardUri("PCAN_USBBUS1", 1, interface="pcan", fd=True, bitrate=1_000_000,
                              data_bitrate=4_000_000)


@pytest.mark.parametrize("text, node_id, words", [
    ("can://can0", None, ["node id", "?node=N"]),
    ("can://can0?node=4", 3, ["node=4", "node_id 3"]),
    ("can://can0?node=32", None, ["node=32", "outside 0..31"]),
    ("can://can0?node=3&interface=socketcn", None, ["'socketcn'", "did you mean 'socketcan'"]),
    ("can:///dev/ttyACM1?interface=slcan&fd=1&node=1", None, ["fd=1", "slcan"]),
    ("can://can0?node=1&fd=yes", None, ["fd='yes'", "0 or 1"]),
    ("can://can0?node=1&bitrate=500000", None, ["socketcan takes its bit rates", "ip link"]),
    ("can://x?interface=pcan&node=1&fd=0&data_bitrate=2000000", None, ["data_bitrate", "fd=1"]),
    ("can://x?interface=pcan&node=1&bitrate=2000000", None, ["bitrate=2000000", "outside"]),
    ("can://?node=1", None, ["needs a channel"]),
    ("can://a-very-long-interface-name?node=1", None, ["not a network interface name"]),
    ("can://can0?node=1&speed=1", None, ["unknown option 'speed'", "node, interface"]),
    ("can:can0", None, ["can://CHANNEL"]),
])
def test_can_errors(text: str, node_id: int | None, words: list[str]) -> None:
    with pytest.raises(BoardUriError) as caught:
        parse_board_uri(text, node_id=node_id)
    for word in words:
        assert word in str(caught.value), (text, str(caught.value))


# ------------------------------------------------------------------ emulated


def test_emulated_forms(tmp_path: Path) -> None:
    assert parse_board_uri("emulated:///tmp/run/2") == EmulatedBoardUri(Path("/tmp/run"), 2)
    uri = parse_board_uri("emulated://out/run/node-5?link=can", node_id=4, base_dir=tmp_path)
    assert uri == EmulatedBoardUri(tmp_path / "out" / "run", 5, link="can", node_id=4)
    assert isinstance(uri, EmulatedBoardUri)
    assert uri.pty_record == tmp_path / "out" / "run" / "node-5" / "can"


@pytest.mark.parametrize("text, words", [
    ("emulated://2", ["must end in the node index"]),
    ("emulated:///tmp/run/", ["must end in the node index"]),
    ("emulated:///tmp/run/abc", ["must end in the node index"]),
    ("emulated:///tmp/run/32", ["index 32", "0..31"]),
    ("emulated:///tmp/run/1?link=cam", ["link='cam'", "did you mean 'can'"]),
    ("emulated:///tmp/run/1?node=2", ["node=2", "node_id 1"]),
    ("emulated:/tmp/run/1", ["emulated://RUN_DIR/INDEX"]),
])
def test_emulated_errors(text: str, words: list[str]) -> None:
    with pytest.raises(BoardUriError) as caught:
        parse_board_uri(text, node_id=1)
    for word in words:
        assert word in str(caught.value), (text, str(caught.value))


def test_emulated_resolves_to_the_recorded_pty(tmp_path: Path) -> None:
    node_dir = tmp_path / "node-2"
    node_dir.mkdir()
    (node_dir / "serial").write_text("/dev/pts/17\n", encoding="utf-8")
    (node_dir / "can").write_text("/dev/pts/18\n", encoding="utf-8")
    serial_uri = parse_board_uri(f"emulated://{tmp_path}/2")
    assert isinstance(serial_uri, EmulatedBoardUri)
    assert serial_uri.resolve() == SerialBoardUri("/dev/pts/17", 921600)
    can_uri = parse_board_uri(f"emulated://{tmp_path}/2?link=can", node_id=6)
    assert isinstance(can_uri, EmulatedBoardUri)
    assert can_uri.resolve() == CanBoardUri("/dev/pts/18", 6, interface="slcan", fd=False)


def test_emulated_resolve_says_what_is_missing(tmp_path: Path) -> None:
    uri = parse_board_uri(f"emulated://{tmp_path}/3")
    assert isinstance(uri, EmulatedBoardUri)
    with pytest.raises(BoardUriError) as caught:
        uri.resolve()
    assert str(tmp_path / "node-3" / "serial") in str(caught.value)
    assert "has not started" in str(caught.value)
    (tmp_path / "node-3").mkdir()
    (tmp_path / "node-3" / "serial").write_text("", encoding="utf-8")
    with pytest.raises(BoardUriError, match="is empty"):
        uri.resolve()
    no_id = EmulatedBoardUri(tmp_path, 3, link="can")
    (tmp_path / "node-3" / "can").write_text("/dev/pts/4\n", encoding="utf-8")
    with pytest.raises(BoardUriError, match="node id"):
        no_id.resolve()


@pytest.fixture(scope="session")
def beacon() -> Path:
    """The native beacon program, built through make as tests/hil do (a no-op when up to date)."""
    makefile = (REPO / "Makefile").read_text(encoding="utf-8")
    fragment = "firmware/ports/native/native.mk"
    files = [] if fragment in makefile else ["-f", "Makefile", "-f", fragment]
    done = subprocess.run(["make", "--no-print-directory", "-C", str(REPO), *files,
                           "build/native/uwbs-node-beacon"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, f"building the beacon failed:\n{done.stdout}\n{done.stderr}"
    return REPO / "build" / "native" / "uwbs-node-beacon"


def test_emulated_uri_finds_the_ptys_of_a_real_native_node(beacon: Path, tmp_path: Path) -> None:
    from uwbswarm_hil.scheduler import Scheduler, parse_scenario

    scenario = parse_scenario({"seconds": 0.05, "swarm": {"max_nodes": 2, "slot_us": 1000},
                               "node": [{"name": "a", "position_m": [0.0, 0.0, 1.0]},
                                        {"name": "b", "position_m": [10.0, 0.0, 1.0]}]}, "test")
    with Scheduler(scenario, beacon, tmp_path, seed=1, horizon_s=0.05) as s:
        for index, node in enumerate(s.nodes):
            serial_uri = parse_board_uri(f"emulated://{tmp_path}/{index}")
            can_uri = parse_board_uri(f"emulated://{tmp_path}/{index}?link=can", node_id=node.node_id)
            assert isinstance(serial_uri, EmulatedBoardUri) and isinstance(can_uri, EmulatedBoardUri)
            assert serial_uri.resolve() == SerialBoardUri(node.serial_path)
            resolved = can_uri.resolve()
            assert isinstance(resolved, CanBoardUri) and resolved.channel == node.can_path
            assert node.serial_path != node.can_path


# ------------------------------------------------------------------ anything else


@pytest.mark.parametrize("text, words", [
    ("", ["empty board URI"]),
    ("  /dev/ttyACM0", ["spaces"]),
    ("serail:///dev/ttyACM0", ["unknown scheme 'serail'", "did you mean 'serial'"]),
    ("http://example.com/board", ["unknown scheme 'http'", "serial:///dev/ttyACM0"]),
    ("ttyACM0", ["not a board URI"]),
])
def test_other_errors(text: str, words: list[str]) -> None:
    with pytest.raises(BoardUriError) as caught:
        parse_board_uri(text)
    for word in words:
        assert word in str(caught.value), (text, str(caught.value))


def test_describe_names_the_link() -> None:
    assert "921600 baud" in parse_board_uri("/dev/ttyACM0").describe()
    assert "CAN FD socketcan:can0, board node 3" in parse_board_uri("can://can0?node=3").describe()
    assert "emulated node 2" in parse_board_uri("emulated:///tmp/r/2").describe()
