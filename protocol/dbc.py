"""Renders ``protocol/odrive_cansimple.dbc``, the DBC of the ODrive CAN Simple frames zswarm uses.

The committed file is this rendering (a test keeps them identical): run
``python -m zswarm.protocol.dbc`` after changing a layout. Messages exist for node ids
``0..DBC_NODES-1`` so ``cantools decode`` names typical logs; the codec itself handles nodes 0..63 by
using each command's node-0 message as the layout template.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from zswarm.protocol.odrive_enums import AxisState, Cmd, ControlMode, InputMode, ProcedureResult

DBC_NAME = "odrive_cansimple.dbc"  # package data of zswarm.protocol


def dbc_text() -> str:
    """The committed DBC, read as package data (works from a wheel as from the source tree)."""
    return resources.files("zswarm.protocol").joinpath(DBC_NAME).read_text(encoding="ascii")
DBC_NODES = 8

Signal = tuple[str, int, int, bool, bool, float, float, str]  # (signal, start bit, bits, signed, float, min, max, unit)
Layout = tuple[Cmd, str, int, bool, list[Signal]]  # (cmd, name, dlc, sender is axis?, signals)
LAYOUTS: list[Layout] = [
    (Cmd.HEARTBEAT, "Heartbeat", 8, True, [
        ("Axis_Error", 0, 32, False, False, 0, 4294967295, ""),
        ("Axis_State", 32, 8, False, False, 0, 255, ""),
        ("Procedure_Result", 40, 8, False, False, 0, 255, ""),
        ("Trajectory_Done_Flag", 48, 8, False, False, 0, 255, ""),
    ]),
    (Cmd.SET_AXIS_STATE, "Set_Axis_State", 4, False, [
        ("Axis_Requested_State", 0, 32, False, False, 0, 13, ""),
    ]),
    (Cmd.GET_ENCODER_ESTIMATES, "Get_Encoder_Estimates", 8, True, [
        ("Pos_Estimate", 0, 32, True, True, -1e7, 1e7, "rev"),
        ("Vel_Estimate", 32, 32, True, True, -1000, 1000, "rev/s"),
    ]),
    (Cmd.SET_CONTROLLER_MODE, "Set_Controller_Mode", 8, False, [
        ("Control_Mode", 0, 32, False, False, 0, 3, ""),
        ("Input_Mode", 32, 32, False, False, 0, 8, ""),
    ]),
    (Cmd.SET_INPUT_VEL, "Set_Input_Vel", 8, False, [
        ("Input_Vel", 0, 32, True, True, -1000, 1000, "rev/s"),
        ("Input_Torque_FF", 32, 32, True, True, -100, 100, "Nm"),
    ]),
    (Cmd.CLEAR_ERRORS, "Clear_Errors", 1, False, [
        ("Identify", 0, 8, False, False, 0, 1, ""),
    ]),
]

def signal_range(frame: str, signal: str) -> tuple[float, float]:
    """(min, max) of a signal as the DBC declares it (what the strict codec accepts)."""
    for _, name, _, _, signals in LAYOUTS:
        if name == frame:
            for sig, _, _, _, _, lo, hi, _ in signals:
                if sig == signal:
                    return float(lo), float(hi)
    raise KeyError(f"{frame}.{signal}")


CHOICES = {
    "Axis_State": AxisState,
    "Axis_Requested_State": AxisState,
    "Procedure_Result": ProcedureResult,
    "Control_Mode": ControlMode,
    "Input_Mode": InputMode,
}


def render() -> str:
    nodes = [f"Axis{n}" for n in range(DBC_NODES)]
    out = ['VERSION ""', "", "", "NS_ :", "", "BS_:", "", f"BU_: Master {' '.join(nodes)}", ""]
    vals, valtypes = [], []
    for node in range(DBC_NODES):
        for cmd, name, dlc, from_axis, signals in LAYOUTS:
            fid = (node << 5) | int(cmd)
            sender, receiver = (f"Axis{node}", "Master") if from_axis else ("Master", f"Axis{node}")
            out.append(f"BO_ {fid} Axis{node}_{name}: {dlc} {sender}")
            for sig, start, bits, signed, is_float, lo, hi, unit in signals:
                sign = "-" if signed else "+"
                out.append(f' SG_ {sig} : {start}|{bits}@1{sign} (1,0) [{lo:g}|{hi:g}] "{unit}" {receiver}')
                if is_float:
                    valtypes.append(f"SIG_VALTYPE_ {fid} {sig} : 1;")
                if sig in CHOICES:
                    pairs = " ".join(f'{int(v)} "{v.name}"' for v in CHOICES[sig])
                    vals.append(f"VAL_ {fid} {sig} {pairs} ;")
            out.append("")
    out += vals + [""] + valtypes + [""]
    return "\n".join(out)


if __name__ == "__main__":  # a developer's tool: rewrites the file in the source tree
    target = Path(__file__).resolve().parent / DBC_NAME
    target.write_text(render(), encoding="ascii")
    print(f"wrote {target}")
