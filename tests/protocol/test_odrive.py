"""ODrive CAN Simple frames: the worked example, DBC identity, strict decoding, cantools on a candump log."""

from __future__ import annotations

import math
import struct
import subprocess
import sys
from importlib import resources

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zswarm.protocol.canbus import from_message, to_message
from zswarm.protocol.dbc import DBC_NAME, dbc_text, render
from zswarm.protocol.odrive import (
    CanFrameError,
    ClearErrors,
    EncoderEstimates,
    Heartbeat,
    SetAxisState,
    SetControllerMode,
    SetInputVel,
    database,
    decode_frame,
    frame_id,
)
from zswarm.protocol.odrive_enums import AxisError, AxisState, ControlMode, InputMode

DBC_FILE = str(resources.files("zswarm.protocol") / DBC_NAME)  # the package data file itself


def test_worked_example_from_the_notes() -> None:
    arb, data = SetInputVel(1, -2.5, 0.25).encode()
    assert arb == 0x02D
    assert data == bytes.fromhex("00 00 20 C0 00 00 80 3E")


FRAMES = [
    SetAxisState(0, AxisState.CLOSED_LOOP_CONTROL),
    SetAxisState(5, AxisState.IDLE),
    SetControllerMode(1, ControlMode.VELOCITY_CONTROL, InputMode.PASSTHROUGH),
    SetInputVel(3, 12.5, 0.0),
    ClearErrors(2),
    Heartbeat(1, int(AxisError.WATCHDOG_TIMER_EXPIRED), AxisState.IDLE, 0, 0),
    EncoderEstimates(0, 123.25, -3.5),
]
# the documented byte layouts, packed with plain struct
PACKED = [
    struct.pack("<I", 8), struct.pack("<I", 1), struct.pack("<II", 2, 1), struct.pack("<ff", 12.5, 0.0),
    struct.pack("<B", 0), struct.pack("<IBBBx", 0x01000000, 1, 0, 0), struct.pack("<ff", 123.25, -3.5),
]


@pytest.mark.parametrize(("frame", "packed"), list(zip(FRAMES, PACKED, strict=True)))
def test_dbc_encoding_is_the_documented_layout_and_round_trips(frame, packed) -> None:
    arb, data = frame.encode()
    assert arb == (frame.node_id << 5) | int(frame.CMD)
    assert data == packed
    assert decode_frame(arb, data) == frame
    assert from_message(to_message(frame)) == frame


def test_committed_dbc_is_the_rendered_one_and_names_every_node() -> None:
    assert dbc_text() == render()
    db = database()
    assert db.get_message_by_frame_id(frame_id(7, 0x0D)).name == "Axis7_Set_Input_Vel"
    decoded = db.decode_message(0x021, struct.pack("<IBBBx", 0x01000000, 8, 0, 0))
    assert decoded["Axis_State"] == "CLOSED_LOOP_CONTROL"


@pytest.mark.parametrize(
    ("arb", "data", "kw", "message"),
    [
        (0x02D, b"\x00" * 7, {}, "7 bytes, expected 8"),
        (0x02D, b"\x00" * 9, {}, "9 bytes, expected 8"),
        (0x02E, b"\x00" * 8, {}, "command 0x0E is not one zswarm speaks"),
        (0x02D, b"\x00" * 8, {"is_extended_id": True}, "extended ids"),
        (0x02D, b"\x00" * 8, {"is_remote_frame": True}, "remote frames"),
        (0x02D, struct.pack("<ff", math.nan, 0), {}, "Input_Vel is nan"),
        (0x02D, struct.pack("<ff", 5000.0, 0), {}, "outside"),
        (0x027, struct.pack("<I", 5), {}, "not a known value"),
        (0x02B, struct.pack("<II", 2, 8), {}, None),
        (0x02B, struct.pack("<II", 4, 1), {}, "outside"),
    ],
)
def test_bad_frames_are_rejected(arb, data, kw, message) -> None:
    if message is None:  # the control: a valid frame of the same shape decodes
        assert decode_frame(arb, data, **kw).input_mode == InputMode.TUNING
        return
    with pytest.raises(CanFrameError, match=message):
        decode_frame(arb, data, **kw)


def test_encoding_is_strict() -> None:
    with pytest.raises(CanFrameError, match="finite"):
        SetInputVel(1, math.inf).encode()
    with pytest.raises(CanFrameError, match="cannot encode"):
        SetInputVel(1, 5000.0).encode()
    with pytest.raises(CanFrameError, match="node id 64"):
        SetInputVel(64, 1.0).encode()


@settings(max_examples=500)
@given(st.integers(0, 0x7FF), st.binary(max_size=9), st.booleans())
def test_fuzzed_frames_decode_or_raise_can_frame_error(arb: int, data: bytes, remote: bool) -> None:
    try:
        frame = decode_frame(arb, data, is_remote_frame=remote)
    except CanFrameError:
        return
    assert frame.encode() == (arb, data) or frame.CMD == 0x01  # heartbeat's unused byte is not checked


def test_cantools_decodes_a_candump_log_of_our_traffic(tmp_path) -> None:
    log = tmp_path / "traffic.log"
    with can.Logger(str(log)) as logger:
        for frame in FRAMES:
            msg = to_message(frame)
            msg.channel = "can0"
            logger(msg)
    out = subprocess.run([sys.executable, "-m", "cantools", "decode", DBC_FILE], input=log.read_text(),
                         capture_output=True, text=True, check=True).stdout
    assert "Axis3_Set_Input_Vel(" in out and "Input_Vel: 12.5 rev/s" in out
    assert "Axis1_Heartbeat(" in out and "Axis_State: IDLE" in out
    assert "Axis0_Set_Axis_State(" in out and "CLOSED_LOOP_CONTROL" in out


def _cantools_bytes(frame) -> bytes:
    from zswarm.protocol.odrive import _template

    return bytes(_template(frame.CMD).encode(frame.signals(), scaling=True, strict=True))


def test_every_frame_packed_directly_gives_cantools_bytes_and_decodes_back() -> None:
    import numpy as np

    from zswarm.protocol.odrive import (
        ClearErrors,
        EncoderEstimates,
        Heartbeat,
        SetAxisState,
        SetControllerMode,
        decode_frame,
    )
    from zswarm.protocol.odrive_enums import AxisState, ControlMode, InputMode, ProcedureResult

    rng = np.random.default_rng(7)
    frames = []
    for _ in range(300):
        frames += [SetInputVel(5, float(rng.uniform(-1000, 1000)), float(rng.uniform(-100, 100))),
                   EncoderEstimates(5, float(rng.uniform(-1e7, 1e7)), float(rng.uniform(-1000, 1000))),
                   Heartbeat(5, int(rng.integers(0, 2**32)), AxisState(int(rng.choice([0, 1, 8]))),
                             int(rng.choice([int(v) for v in ProcedureResult])), int(rng.integers(0, 2)))]
    frames += [SetInputVel(5, -1000.0), SetInputVel(5, 1000.0), SetInputVel(5, -0.0), SetInputVel(5, 5e-45),
               SetAxisState(3, AxisState.CLOSED_LOOP_CONTROL), SetControllerMode(3, ControlMode.VELOCITY_CONTROL,
                                                                                 InputMode.PASSTHROUGH),
               ClearErrors(3, 1)]
    for frame in frames:
        arb, data = frame.encode()
        assert data == _cantools_bytes(frame), frame  # the direct packing and cantools' strict encoding agree
        again = decode_frame(arb, data)
        assert again == frame or isinstance(frame, SetInputVel | EncoderEstimates)  # floats round to float32
        assert decode_frame(arb, _cantools_bytes(again)) == again


def test_set_input_vel_out_of_range_is_refused_by_the_strict_path() -> None:
    for bad in (1000.001, -1e6, float("nan"), float("inf")):
        with pytest.raises(CanFrameError):
            SetInputVel(5, bad).encode()
    with pytest.raises(CanFrameError):
        SetInputVel(64, 1.0).encode()  # node ids are 6 bits
