"""Reading the user's files within bounds: size, text, JSON nesting and number length.

A file the toolkit reads for its user (a waypoint table, a gains file, a saved trajectory) may be
anything: a binary file given by mistake, a megabyte of ``[``, a number of five thousand digits.
Python's own readers answer those with a ``UnicodeDecodeError``, a ``RecursionError`` or a
``ValueError`` about integer string conversion; these readers refuse each with an
:class:`~microflight.InvalidInput` that names the file and what is wrong, before anything large is
built from it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from microflight.errors import InvalidInput

__all__ = ["JSON_MEMORY_PER_BYTE", "MAX_CONFIG_BYTES", "MAX_DATA_BYTES", "MAX_JSON_DEPTH",
           "MAX_NUMBER_LENGTH",
           "decode_text", "json_depth", "parse_json", "read_json", "read_text"]

#: Largest settings file (gains, options) read, in bytes: a gains file is well under a kilobyte.
MAX_CONFIG_BYTES = 16 << 20
#: Largest data file (a saved trajectory) read, in bytes: 10^6 segments of degree 7 in x, y, z
#: take about 0.5 GB of JSON.
MAX_DATA_BYTES = 1 << 30
#: Deepest nesting of JSON arrays and objects accepted (a trajectory file needs 3 levels).
MAX_JSON_DEPTH = 32
#: Longest JSON number accepted, in characters (a double needs at most 24).
MAX_NUMBER_LENGTH = 100
#: Memory that parsing one byte of a JSON file of numbers takes at its peak, in bytes: measured
#: 6.7 for a saved trajectory of 2 x 10^4 segments (a float object and a list slot for each
#: number of about 20 characters, then the arrays), rounded up.
JSON_MEMORY_PER_BYTE = 7

_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)


def read_text(path: str | Path, what: str, *, max_bytes: int = MAX_CONFIG_BYTES) -> str:
    """The UTF-8 text of a file of at most ``max_bytes`` bytes.

    At most ``max_bytes + 1`` bytes are read, so a device or a pipe that never ends is refused
    too.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    what : str
        How the messages name it, e.g. ``"--gains: gains.json"``.
    max_bytes : int
        The largest size accepted.

    Returns
    -------
    str
        Its text.

    Raises
    ------
    microflight.InvalidInput
        The file is larger than ``max_bytes``, holds a NUL byte or is not UTF-8 text.
    """
    with open(path, "rb") as fh:
        raw = fh.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise InvalidInput(f"{what}: larger than {_size(max_bytes)}, the most this file may hold")
    return decode_text(raw, what)


def decode_text(raw: bytes, what: str) -> str:
    """``raw`` decoded as UTF-8 text; :class:`~microflight.InvalidInput` for a binary file.

    Parameters
    ----------
    raw : bytes
        The file's bytes.
    what : str
        How the messages name the file.

    Returns
    -------
    str
        The text.
    """
    nul = raw.find(b"\0")
    if nul >= 0:
        raise InvalidInput(f"{what}: not a text file (a NUL byte at offset {nul})")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidInput(f"{what}: not a text file (byte 0x{raw[exc.start]:02x} at offset "
                           f"{exc.start} is not UTF-8)") from None


def json_depth(text: str | bytes) -> int:
    """The deepest nesting of arrays and objects in JSON ``text`` (brackets inside strings do
    not count), found without parsing it.

    Parameters
    ----------
    text : str or bytes
        The JSON text.

    Returns
    -------
    int
        0 for a bare value, 1 for a flat list, ...
    """
    raw = text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text
    b = np.frombuffer(_STRING.sub(b'""', raw), np.uint8)
    opens = (b == ord("[")) | (b == ord("{"))
    marks = np.flatnonzero(opens | (b == ord("]")) | (b == ord("}")))  # brackets only
    return int(np.cumsum(np.where(opens[marks], 1, -1)).max(initial=0))


def parse_json(text: str, what: str) -> object:
    """``json.loads(text)`` with the nesting and the length of numbers bounded.

    Parameters
    ----------
    text : str
        The JSON text.
    what : str
        How the messages name its source, e.g. ``"--waypoints: path.json"``.

    Returns
    -------
    object
        The parsed value.

    Raises
    ------
    microflight.InvalidInput
        Not valid JSON (the message gives the line), nested deeper than
        :data:`MAX_JSON_DEPTH`, or a number longer than :data:`MAX_NUMBER_LENGTH` characters.
    """
    depth = json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise InvalidInput(f"{what}: JSON nested {depth} levels deep; at most {MAX_JSON_DEPTH} "
                           "are accepted")

    def bounded(convert):
        def parse(s: str):
            if len(s) > MAX_NUMBER_LENGTH:
                line = text.count("\n", 0, max(text.find(s), 0)) + 1
                raise InvalidInput(f"{what}, line {line}: a number of {len(s)} characters; at "
                                   f"most {MAX_NUMBER_LENGTH} are accepted")
            return convert(s)

        return parse

    try:
        return json.loads(text, parse_int=bounded(int), parse_float=bounded(float))
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{what}, line {exc.lineno}: not valid JSON ({exc.msg})") from None


def read_json(path: str | Path, what: str, *, max_bytes: int = MAX_CONFIG_BYTES) -> object:
    """The value of a JSON file, read by :func:`read_text` and parsed by :func:`parse_json`.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    what : str
        How the messages name it, e.g. ``"--gains: gains.json"``.
    max_bytes : int
        The largest size accepted.

    Returns
    -------
    object
        The parsed value.
    """
    return parse_json(read_text(path, what, max_bytes=max_bytes), what)


def _size(n: int) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"
