"""ODrive CAN Simple frames: packed and unpacked from the layouts the DBC is rendered from, strictly.

11-bit id = ``(node_id << 5) | cmd``; little-endian payloads. The frames' one table is
:data:`zswarm.protocol.dbc.LAYOUTS` (``docs/can.md`` renders it); each command's :class:`_Packing` is a
``struct`` built from it, giving cantools' own bytes (a test checks every frame), and a value outside its DBC
range takes cantools' strict encoder, which names what is wrong.

Frames are plain ``(arbitration_id, data)`` pairs here (no python-can import: the bus adapter converts).
Anything malformed -- unknown command, wrong length, extended or remote frame, NaN, a value outside
the DBC range or not in its value table -- raises :class:`CanFrameError`.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import ClassVar

import cantools
from cantools.database.errors import Error as CantoolsError

from zswarm.errors import ProtocolError
from zswarm.protocol.dbc import CHOICES, DBC_NAME, LAYOUTS, Signal, dbc_text
from zswarm.protocol.odrive_enums import AxisState, Cmd, ControlMode, InputMode

MAX_NODE = 63
# s: how often an axis sends its heartbeat and its encoder estimates (the ODrive firmware's defaults, which the
# emulated axes keep and the HIL checks expect)
HEARTBEAT_PERIOD, ENCODER_PERIOD = 0.1, 0.01
Signals = dict[str, float | int]  # a frame's signals by name, as the DBC names them


class CanFrameError(ProtocolError):
    """A CAN frame that is not a valid ODrive CAN Simple frame of ours."""


@lru_cache(maxsize=1)
def database() -> cantools.database.Database:
    """The DBC, loaded once (package data)."""
    db = cantools.database.load_string(dbc_text(), database_format="dbc", strict=True)
    if not isinstance(db, cantools.database.Database):  # (a DBC always loads as a CAN database)
        raise TypeError(f"{DBC_NAME} loaded as a {type(db).__name__}, not a CAN database")
    return db


@cache
def _template(cmd: int) -> cantools.database.Message:
    return database().get_message_by_frame_id(int(cmd))  # node 0 holds the layout of every node


def frame_id(node_id: int, cmd: Cmd | int) -> int:
    if type(node_id) is int and 0 <= node_id <= MAX_NODE:
        return (node_id << 5) | cmd
    if isinstance(node_id, bool) or not isinstance(node_id, int) or not 0 <= node_id <= MAX_NODE:
        raise CanFrameError(f"node id {node_id!r} must be an integer in 0..{MAX_NODE}")
    return (node_id << 5) | int(cmd)


def split_id(arbitration_id: int) -> tuple[int, int]:
    return arbitration_id >> 5, arbitration_id & 0x1F


@dataclass(frozen=True)
class Frame:
    """Base of the decoded frames; ``node_id`` is the axis."""

    CMD: ClassVar[Cmd]
    node_id: int

    def signals(self) -> Signals:
        raise NotImplementedError

    def encode(self) -> tuple[int, bytes]:
        """(arbitration id, data) through the DBC, strict (range, value set, finiteness).

        Values in their DBC ranges are packed directly from the DBC's layout (:class:`_Packing`: the same
        bytes as cantools', a test checks every frame; ~1 us instead of ~5-15 us, and the world sends 7,000
        frames a second at 32 robots); anything else takes cantools' strict path, which names what is wrong.
        """
        values = self.signals()
        packing = _PACKINGS[self.CMD]
        if packing.fits(values):
            return frame_id(self.node_id, self.CMD), packing.pack(values)
        for name, value in values.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise CanFrameError(f"{type(self).__name__}.{name} is {value!r}, must be finite")
        try:
            data = _template(self.CMD).encode(values, scaling=True, strict=True)
        except (CantoolsError, ValueError, KeyError) as err:
            raise CanFrameError(f"cannot encode {type(self).__name__}: {err}") from err
        return frame_id(self.node_id, self.CMD), bytes(data)


@dataclass(frozen=True)
class SetAxisState(Frame):
    CMD: ClassVar[Cmd] = Cmd.SET_AXIS_STATE
    state: AxisState

    def signals(self) -> Signals:
        return {"Axis_Requested_State": int(self.state)}


@dataclass(frozen=True)
class SetControllerMode(Frame):
    CMD: ClassVar[Cmd] = Cmd.SET_CONTROLLER_MODE
    control_mode: ControlMode = ControlMode.VELOCITY_CONTROL
    input_mode: InputMode = InputMode.PASSTHROUGH

    def signals(self) -> Signals:
        return {"Control_Mode": int(self.control_mode), "Input_Mode": int(self.input_mode)}


@dataclass(frozen=True)
class SetInputVel(Frame):
    CMD: ClassVar[Cmd] = Cmd.SET_INPUT_VEL
    velocity: float  # rev/s at the motor
    torque_ff: float = 0.0  # Nm

    def signals(self) -> Signals:
        return {"Input_Vel": float(self.velocity), "Input_Torque_FF": float(self.torque_ff)}


@dataclass(frozen=True)
class ClearErrors(Frame):
    CMD: ClassVar[Cmd] = Cmd.CLEAR_ERRORS
    identify: int = 0

    def signals(self) -> Signals:
        return {"Identify": int(self.identify)}


@dataclass(frozen=True)
class Heartbeat(Frame):
    CMD: ClassVar[Cmd] = Cmd.HEARTBEAT
    axis_error: int
    axis_state: AxisState
    procedure_result: int = 0
    trajectory_done: int = 0

    def signals(self) -> Signals:
        return {"Axis_Error": int(self.axis_error), "Axis_State": int(self.axis_state),
                "Procedure_Result": int(self.procedure_result), "Trajectory_Done_Flag": int(self.trajectory_done)}


@dataclass(frozen=True)
class EncoderEstimates(Frame):
    CMD: ClassVar[Cmd] = Cmd.GET_ENCODER_ESTIMATES
    position: float  # rev
    velocity: float  # rev/s

    def signals(self) -> Signals:
        return {"Pos_Estimate": float(self.position), "Vel_Estimate": float(self.velocity)}


class _Packing:
    """One command's DBC layout as a :class:`struct.Struct`: every zswarm signal is byte-aligned little-endian
    (8, 16 or 32 bits; floats are IEEE single), so a frame packs and unpacks in one call."""

    _CODES: ClassVar[dict[tuple[int, bool], str]] = {(8, False): "B", (16, False): "H", (32, False): "I",
                                                     (8, True): "b", (16, True): "h", (32, True): "i"}

    def __init__(self, command: Cmd, dlc: int, signals: list[Signal]) -> None:
        self.command = command
        fmt, at = "<", 0
        self.names: list[str] = []
        self.ranges: list[tuple[float, float, bool]] = []
        for name, start, bits, signed, is_float, lo, hi, _unit in sorted(signals, key=lambda sig: sig[1]):
            if start % 8 or start < at:
                raise ValueError(f"signal {name} is not byte-aligned after the previous one")
            fmt += "x" * ((start - at) // 8) + ("f" if is_float else self._CODES[(bits, signed)])
            at = start + bits
            self.names.append(name)
            self.ranges.append((float(lo), float(hi), is_float))
        self.struct = struct.Struct(fmt + "x" * (dlc - at // 8))
        self.choices = {n: frozenset(int(v) for v in CHOICES[n]) for n in self.names if n in CHOICES}

    def fits(self, values: Signals) -> bool:
        """Every value in its DBC range, of its kind (NaN fails every comparison)."""
        for name, (lo, hi, is_float) in zip(self.names, self.ranges, strict=True):
            v = values[name]
            if not (lo <= v <= hi) or (not is_float and type(v) is not int):
                return False
        return True

    def pack(self, values: Signals) -> bytes:
        return self.struct.pack(*[values[n] for n in self.names])

    def unpack(self, data: bytes, frame: str) -> Signals:
        """The signals of ``data``, checked as the DBC declares them (length, finiteness, range, value set);
        CanFrameError naming the ``frame`` and the signal otherwise."""
        if len(data) != self.struct.size:
            raise CanFrameError(f"{frame} ({self.command.name}): {len(data)} bytes, expected {self.struct.size}")
        values = dict(zip(self.names, self.struct.unpack(data), strict=True))
        for name, (lo, hi, _) in zip(self.names, self.ranges, strict=True):
            value = values[name]
            if isinstance(value, float) and not math.isfinite(value):
                raise CanFrameError(f"{frame}: {name} is {value!r}")
            if value < lo or value > hi:
                raise CanFrameError(f"{frame}: {name} = {value!r} outside [{lo:g}, {hi:g}]")
            if name in self.choices and int(value) not in self.choices[name]:
                raise CanFrameError(f"{frame}: {name} = {value!r} is not a known value")
        return values


_PACKINGS = {cmd: _Packing(cmd, dlc, signals) for cmd, _, dlc, _, signals in LAYOUTS}

_BUILD: dict[Cmd, Callable[[int, Signals], Frame]] = {
    Cmd.SET_AXIS_STATE: lambda n, s: SetAxisState(n, AxisState(int(s["Axis_Requested_State"]))),
    Cmd.SET_CONTROLLER_MODE: lambda n, s: SetControllerMode(n, ControlMode(int(s["Control_Mode"])),
                                                            InputMode(int(s["Input_Mode"]))),
    Cmd.SET_INPUT_VEL: lambda n, s: SetInputVel(n, float(s["Input_Vel"]), float(s["Input_Torque_FF"])),
    Cmd.CLEAR_ERRORS: lambda n, s: ClearErrors(n, int(s["Identify"])),
    Cmd.HEARTBEAT: lambda n, s: Heartbeat(n, int(s["Axis_Error"]), AxisState(int(s["Axis_State"])),
                                          int(s["Procedure_Result"]), int(s["Trajectory_Done_Flag"])),
    Cmd.GET_ENCODER_ESTIMATES: lambda n, s: EncoderEstimates(n, float(s["Pos_Estimate"]), float(s["Vel_Estimate"])),
}


def decode_frame(arbitration_id: int, data: bytes | bytearray, *, is_extended_id: bool = False,
                 is_remote_frame: bool = False) -> Frame:
    """Strictly decode one frame; CanFrameError for anything that is not exactly one of ours."""
    if is_extended_id:
        raise CanFrameError(f"frame 0x{arbitration_id:X}: extended ids are not CAN Simple")
    if is_remote_frame:
        raise CanFrameError(f"frame 0x{arbitration_id:03X}: remote frames are not used")
    if not isinstance(arbitration_id, int) or not 0 <= arbitration_id <= 0x7FF:
        raise CanFrameError(f"arbitration id {arbitration_id!r} is not an 11-bit id")
    node, cmd = split_id(arbitration_id)
    try:
        command = Cmd(cmd)
    except ValueError:
        raise CanFrameError(f"frame 0x{arbitration_id:03X}: command 0x{cmd:02X} is not one zswarm speaks") from None
    # the DBC's layout (byte-aligned little-endian: struct) and its ranges and value sets
    signals = _PACKINGS[command].unpack(bytes(data), f"frame 0x{arbitration_id:03X}")
    return _BUILD[command](node, signals)
