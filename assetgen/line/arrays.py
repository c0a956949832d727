"""A report's bulky arrays in ``ID.curves.npz`` beside it: per PC the B-spline's knots, coefficients, targets and
target errors, and the viseme channels (``numpy.load`` reads it). The JSON report keeps what a reader looks at;
these arrays were three quarters of it.

Times (the knots, ``target_times``: seconds, a long line's need float64) and the bounds γ are float64; the
curves' values (the PCs' and the viseme channels' coefficients, the targets' value, weight, lo and hi, the target
errors) are float32, the precision the line's glTF and USD files hold the weights at (``STORED``): half their
bytes, and a curve re-evaluated from them is within 1e-6 of the solve's. The targets' times are stored once when
the PCs share them (a line's do). A report's values are built at this precision (``as_stored``), so the report an
export returns is the one ``LineReport.read`` reads back.

Written as a stored (uncompressed) zip with fixed entry times, so equal curves give equal bytes on any machine
(``numpy.savez`` stamps the clock's time; zlib's output differs between its builds).
"""
from __future__ import annotations

import io
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..atomic import write_bytes
from ..errors import SchemaError

SUFFIX = ".curves.npz"
_STAMP = (1980, 1, 1, 0, 0, 0)  # the zip format's first date: no clock in the bytes


STORED = np.dtype("<f4")  # the curves' values; knots and bounds stay float64


def as_stored(values) -> np.ndarray:
    """``values`` as the file holds them: float32, back as float64."""
    return np.asarray(values, dtype=np.float64).astype(STORED).astype(np.float64)


def arrays_of(components, channels, solve=()) -> dict[str, np.ndarray]:
    """The arrays of ``components`` (``report.ReportComponent``), ``channels`` (``report.VisemeChannels`` or None)
    and the ``solve`` reports' target errors, each stored once: ``knots``, ``coefficients``, ``targets`` and
    ``target_errors`` stacked when every PC has the same shapes (a line's PCs share its knot vector), else
    ``knots_J``... per PC; the channels' knots only where they differ."""
    arrays = {"gamma_used": np.array([c.gamma_used for c in components], dtype=float)}
    columns = {"knots": [c.knots for c in components], "coefficients": [c.coefficients.astype(STORED) for c in components],
               "target_times": [np.ascontiguousarray(c.targets[:, 0]) for c in components],
               "targets": [c.targets[:, 1:].astype(STORED) for c in components],
               "target_errors": [np.array(r.target_errors, dtype=STORED) for r in solve]}
    for name, parts in columns.items():
        if not parts:
            continue
        if name in ("knots", "target_times") and all(np.array_equal(p, parts[0]) for p in parts):
            arrays[name] = parts[0]
        elif name not in ("knots", "target_times") and len({p.shape for p in parts}) == 1:
            arrays[name] = np.stack(parts)
        else:
            arrays.update({f"{name}_{j}": p for j, p in enumerate(parts)})
    if channels is not None:
        if not np.array_equal(channels.knots, arrays.get("knots")):
            arrays["channels_knots"] = channels.knots
        arrays.update(channels_coefficients=channels.coefficients.astype(STORED), channels_visemes=np.array(channels.visemes),
                      channels_policy=np.array(channels.policy), channels_gamma_scale=np.array(channels.gamma_scale),
                      channels_note=np.array(channels.note))
    return arrays


def write_arrays(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    """``arrays`` as an .npz at ``path``, atomically, the same bytes for the same arrays."""
    return write_bytes(path, npz_bytes(arrays))


# The zip records (APPNOTE 4.3.7, 4.3.12, 4.3.16) of a stored archive written in one pass: the same bytes Python's
# zipfile writes for these entries (ZipInfo at _STAMP, made on Unix, 0o644), built here without its per-entry
# machinery, which took most of the time of a line's file
_LOCAL = struct.Struct("<4s2B4HL2L2H")
_CENTRAL = struct.Struct("<4s4B4HL2L5H2L")
_END = struct.Struct("<4s4H2LH")
_VERSION = 20  # 2.0: what a stored entry needs
_DOS_TIME = _STAMP[3] << 11 | _STAMP[4] << 5 | _STAMP[5] // 2
_DOS_DATE = (_STAMP[0] - 1980) << 9 | _STAMP[1] << 5 | _STAMP[2]
_ATTRIBUTES = 0o644 << 16
_ZIP32 = 1 << 30  # past this many bytes (or 65535 entries) zipfile writes its zip64 records: left to it
_HEADERS: dict[tuple, bytes] = {}  # an array's .npy header by its dtype, order and shape


def _npy(array: np.ndarray) -> tuple[bytes, bytes]:
    """(the .npy header, the data) ``numpy.lib.format.write_array`` writes for ``array`` (its format version and
    padding; Fortran order only for an array that is Fortran-contiguous and not C-contiguous). The header is numpy's
    own, from writing the array once per dtype, order and shape."""
    fortran = bool(array.flags.f_contiguous and not array.flags.c_contiguous)
    key = (array.dtype, fortran, array.shape)
    header = _HEADERS.get(key)
    if header is None:
        buffer = io.BytesIO()
        np.lib.format.write_array(buffer, array, allow_pickle=False)
        written = buffer.getvalue()
        header = written[: len(written) - array.nbytes]
        if len(_HEADERS) < 4096:
            _HEADERS[key] = header
    return header, array.tobytes("F" if fortran else "C")


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """The stored .npz of ``arrays``: entries ``NAME.npy`` in order, float arrays little-endian, float32 ones as
    float32 and any other as float64."""
    entries = []
    for name, array in arrays.items():
        array = np.asarray(array)
        if array.dtype.kind == "f":
            array = array.astype("<f4" if array.dtype == STORED else "<f8")
        elif array.dtype.hasobject:
            raise ValueError(f"{name}: object arrays are not written")
        entries.append((f"{name}.npy", *_npy(array)))
    if sum(len(h) + len(d) for _, h, d in entries) > _ZIP32 or len(entries) >= 0xFFFF or not all(n.isascii() for n, _, _ in entries):
        return _zipped(entries)
    parts, central, offset = [], [], 0
    for name, header, data in entries:
        encoded, size = name.encode("ascii"), len(header) + len(data)
        crc = zlib.crc32(data, zlib.crc32(header))
        parts += [_LOCAL.pack(b"PK\x03\x04", _VERSION, 0, 0, 0, _DOS_TIME, _DOS_DATE, crc, size, size, len(encoded), 0),
                  encoded, header, data]
        central += [_CENTRAL.pack(b"PK\x01\x02", _VERSION, 3, _VERSION, 0, 0, 0, _DOS_TIME, _DOS_DATE, crc, size, size,
                                  len(encoded), 0, 0, 0, 0, _ATTRIBUTES, offset), encoded]
        offset += _LOCAL.size + len(encoded) + size
    directory = b"".join(central)
    return b"".join([*parts, directory, _END.pack(b"PK\x05\x06", 0, 0, len(entries), len(entries), len(directory), offset, 0)])


def _zipped(entries: list[tuple[str, bytes, bytes]]) -> bytes:
    """The same archive through zipfile (zip64 records, names beyond ASCII)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as archive:
        for name, header, data in entries:
            entry = zipfile.ZipInfo(name, date_time=_STAMP)
            entry.create_system = 3  # the same header on every platform (Windows would write 0)
            entry.external_attr = 0o644 << 16
            archive.writestr(entry, header + data)
    return buffer.getvalue()


def read_arrays(path: Path, report: Path | str) -> dict[str, np.ndarray]:
    """The arrays of ``path``; ``SchemaError`` naming it (and the report that points to it) when it is missing,
    damaged or not ours."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise SchemaError(f"{report}: /outputs/curves: {path.name} is not beside it; copy it with the report, or "
                          "export the line again") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise SchemaError(f"{report}: /outputs/curves: {path} cannot be read ({error}); export the line again") from None


def target_errors_of(arrays: dict[str, np.ndarray], count: int, where: Path | str) -> list[list[float]]:
    """Per PC its target errors, from ``read_arrays``."""
    try:
        whole = arrays.get("target_errors")
        return [(arrays[f"target_errors_{j}"] if whole is None else whole[j]).astype(np.float64).tolist() for j in range(count)]
    except (KeyError, IndexError) as error:
        raise SchemaError(f"{where}: /outputs/curves: the file lacks {error}; export the line again") from None


def components_of(arrays: dict[str, np.ndarray], where: Path | str) -> tuple[list[dict], dict | None]:
    """(per PC {knots, coefficients, gamma_used, targets}, the channels' {knots, visemes, coefficients, policy,
    gamma_scale, note} or None) from ``read_arrays``, as the report's JSON once held them (targets as rows)."""
    try:
        gamma = arrays["gamma_used"]

        def part(name: str, j: int) -> np.ndarray:
            whole = arrays.get(name)
            if whole is None:
                return arrays[f"{name}_{j}"]
            return whole if name in ("knots", "target_times") else whole[j]

        def targets(j: int) -> np.ndarray:  # (M, 5): the times beside the other columns; before, all in one float64
            if "target_times" not in arrays and "target_times_0" not in arrays:
                return part("targets", j)
            return np.column_stack([part("target_times", j), part("targets", j).astype(np.float64)])

        components = [{"knots": part("knots", j), "coefficients": part("coefficients", j).astype(np.float64),
                       "gamma_used": float(gamma[j]), "targets": targets(j)} for j in range(len(gamma))]
        channels = None
        if "channels_coefficients" in arrays:
            channels = {"knots": arrays.get("channels_knots", arrays.get("knots")), "visemes": [str(v) for v in arrays["channels_visemes"]],
                        "coefficients": arrays["channels_coefficients"], "policy": str(arrays["channels_policy"]),
                        "gamma_scale": float(arrays["channels_gamma_scale"]), "note": str(arrays["channels_note"])}
    except (KeyError, IndexError, TypeError) as error:
        raise SchemaError(f"{where}: /outputs/curves: the file lacks {error}; export the line again") from None
    except ValueError as error:  # columns of different lengths
        raise SchemaError(f"{where}: /outputs/curves: its arrays do not fit together ({error}); export the line again") from None
    return components, channels
