"""The bus's sample layouts as ctypes structures, checked against the Rust definitions.

The layouts exist once, in Rust (`emsus-types`'s `samples.rs`). `emsus layout --json` prints every
sample type as iceoryx2 sees it (`types`: its type name, size, alignment and each field's name,
offset, size and type) and the protocol's names and numbers (`protocol`: service names and
settings, state and command codes, waits, the drop hash, the replay format), which the role reads
from there instead of a copy of its own. The structures here mirror the ones a controller uses, and `check` compares them with
that output field by field: a controller refuses to start on any difference, naming the field.
"""

import ctypes


def _typed(name):
    """A class decorator giving a structure the iceoryx2 type name `name`."""

    def wrap(cls):
        cls.type_name = classmethod(lambda _cls: name)
        return cls

    return wrap


@_typed("emsus.PlantCorner.v1")
class PlantCorner(ctypes.Structure):
    """One corner of `PlantState`."""

    _fields_ = [
        ("deflection_m", ctypes.c_double),
        ("deflection_m_per_s", ctypes.c_double),
        ("body_acc_m_per_s2", ctypes.c_double),
        ("body_m_per_s", ctypes.c_double),
        ("tyre_load_n", ctypes.c_double),
        ("in_contact", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]


@_typed("emsus.PlantState.v2")
class PlantState(ctypes.Structure):
    """`PlantState{k}`: the plant's outputs at t_k."""

    _fields_ = [
        ("run_id", ctypes.c_uint64),
        ("step", ctypes.c_uint64),
        ("heave_acc_m_per_s2", ctypes.c_double),
        ("pitch_acc_rad_per_s2", ctypes.c_double),
        ("roll_acc_rad_per_s2", ctypes.c_double),
        ("heave_m", ctypes.c_double),
        ("pitch_rad", ctypes.c_double),
        ("roll_rad", ctypes.c_double),
        ("corners", PlantCorner * 4),
        ("road_m", ctypes.c_double * 4),
    ]


@_typed("emsus.CurrentCommand.v1")
class CurrentCommand(ctypes.Structure):
    """`CurrentCommand{k, corner}`: one controller's command for step k."""

    _fields_ = [
        ("run_id", ctypes.c_uint64),
        ("step", ctypes.c_uint64),
        ("corner", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("current_a", ctypes.c_double),
    ]


@_typed("emsus.StepsDone.v1")
class StepsDone(ctypes.Structure):
    """A role's entry on its progress board."""

    _fields_ = [("run_id", ctypes.c_uint64), ("steps", ctypes.c_uint64)]


@_typed("emsus.RoleStatus.v4")
class RoleStatus(ctypes.Structure):
    """What a role reports to the supervisor."""

    _fields_ = [
        ("run_id", ctypes.c_uint64),
        ("step", ctypes.c_uint64),
        ("role", ctypes.c_uint32),
        ("state", ctypes.c_uint32),
        ("rejected", ctypes.c_uint64),
        ("deadline_misses", ctypes.c_uint64),
        ("latency_p99_ns", ctypes.c_uint64),
        ("latency_max_ns", ctypes.c_uint64),
        ("dropped", ctypes.c_uint64),
        ("handled", ctypes.c_uint64),
        ("stepping_ns", ctypes.c_uint64),
        ("scenario_hash", ctypes.c_uint64),
        ("version", ctypes.c_uint64),
    ]


@_typed("emsus.Control.v2")
class Control(ctypes.Structure):
    """Supervisor commands."""

    _fields_ = [
        ("run_id", ctypes.c_uint64),
        ("step", ctypes.c_uint64),
        ("command", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("realtime_start_ns", ctypes.c_uint64),
        ("scenario_hash", ctypes.c_uint64),
        ("version", ctypes.c_uint64),
    ]


#: Every structure a Python controller puts on the bus or reads from it, by its Rust name.
STRUCTURES = {
    cls.__name__: cls
    for cls in (PlantCorner, PlantState, CurrentCommand, StepsDone, RoleStatus, Control)
}

_SCALARS = {
    ctypes.c_uint64: "u64",
    ctypes.c_uint32: "u32",
    ctypes.c_uint16: "u16",
    ctypes.c_uint8: "u8",
    ctypes.c_int64: "i64",
    ctypes.c_int32: "i32",
    ctypes.c_int16: "i16",
    ctypes.c_int8: "i8",
    ctypes.c_double: "f64",
    ctypes.c_float: "f32",
    ctypes.c_bool: "bool",
}


def rust_type(ctype):
    """The Rust spelling of a ctypes field type, as `emsus layout --json` writes it."""
    if ctype in _SCALARS:
        return _SCALARS[ctype]
    if issubclass(ctype, ctypes.Array):
        return f"[{rust_type(ctype._type_)}; {ctype._length_}]"
    return ctype.__name__


class LayoutMismatch(Exception):
    """A Python structure differs from the Rust definition."""


def types_of(document):
    """The sample types of `emsus layout --json`'s document (or a list of them)."""
    return document["types"] if isinstance(document, dict) else document


def differences(rust_layouts, structures=None):
    """Every difference between `structures` (default `STRUCTURES`) and the layouts of
    `emsus layout --json` (its document, or its list of types), one sentence each naming the type
    and the field."""
    structures = STRUCTURES if structures is None else structures
    by_name = {t["rust"]: t for t in types_of(rust_layouts)}
    found = []
    for name, cls in structures.items():
        rust = by_name.get(name)
        if rust is None:
            found.append(f"{name}: no such type in `emsus layout --json`")
            continue
        ours = {
            "type_name": cls.type_name(),
            "size": ctypes.sizeof(cls),
            "align": ctypes.alignment(cls),
        }
        for key, value in ours.items():
            if rust[key] != value:
                found.append(f"{name}: {key} is {value!r} here, {rust[key]!r} in Rust")
        fields = {}
        for field, ctype in cls._fields_:
            fields[field] = {
                "offset": getattr(cls, field).offset,
                "size": getattr(cls, field).size,
                "ty": rust_type(ctype),
            }
        for f in rust["fields"]:
            here = fields.pop(f["name"], None)
            if here is None:
                found.append(f"{name}.{f['name']}: missing here (Rust has it at offset {f['offset']})")
                continue
            for key in ("offset", "size", "ty"):
                if here[key] != f[key]:
                    found.append(
                        f"{name}.{f['name']}: {key} is {here[key]!r} here, {f[key]!r} in Rust"
                    )
        for extra in fields:
            found.append(f"{name}.{extra}: not in the Rust definition")
    return found


def check(rust_layouts, structures=None):
    """Raises `LayoutMismatch` naming every differing field (see `differences`)."""
    found = differences(rust_layouts, structures)
    if found:
        raise LayoutMismatch(
            "the Python sample layouts differ from this emsus's (`emsus layout --json`):\n  "
            + "\n  ".join(found)
        )


_CODES = {ctypes.c_uint64: "Q", ctypes.c_uint32: "I", ctypes.c_double: "d"}


def flat(cls, prefix=""):
    """The scalar fields of a structure in memory order, nested structures and arrays expanded:
    a list of (dotted name, struct code)."""
    out = []
    for name, ctype in cls._fields_:
        out += _flat_one(ctype, prefix + name)
    return out


def _flat_one(ctype, name):
    if ctype in _CODES:
        return [(name, _CODES[ctype])]
    if issubclass(ctype, ctypes.Array):
        out = []
        for i in range(ctype._length_):
            out += _flat_one(ctype._type_, f"{name}[{i}]")
        return out
    return flat(ctype, name + ".")


def unpacker(cls):
    """A `struct.Struct` that reads a whole `cls` in one call, and the index of each scalar field
    in its tuple (by dotted name, e.g. `corners[0].body_m_per_s`). The structures have no
    padding, which the size check confirms."""
    import struct

    fields = flat(cls)
    s = struct.Struct("<" + "".join(code for _, code in fields))
    if s.size != ctypes.sizeof(cls):
        raise LayoutMismatch(f"{cls.__name__}: packed size {s.size} != {ctypes.sizeof(cls)}")
    return s, {name: i for i, (name, _) in enumerate(fields)}, [
        i for i, (_, code) in enumerate(fields) if code == "d"
    ]
