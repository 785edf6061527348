"""Writing files: atomically (a finished file appears whole or not at all), under names
made from user text that cannot leave their folder."""

from __future__ import annotations

import os
import tempfile
import unicodedata
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``
    (with the permissions a plain ``open`` would give), on failure it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(handle)
    try:
        yield Path(name)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(name, 0o666 & ~umask)
        os.replace(name, path)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise


#: A file stem made from user text (a scenario's name) holds at most this many characters,
#: and this many bytes as UTF-8: the outputs add a suffix ("-react.npz", "-trajectories.png")
#: and the atomic write a temporary prefix, and a file name may hold 255 bytes.
MAX_STEM, MAX_STEM_BYTES = 100, 200
#: Characters no file name may hold on one of the systems the package runs on: the path
#: separators of POSIX and Windows, and Windows' reserved ones.
_RESERVED = frozenset('/\\:*?"<>|')
#: ... nor these Unicode categories: control characters (NUL, newline, …), line and
#: paragraph separators, and lone surrogates (not encodable as a file name).
_BAD_CATEGORIES = frozenset({"Cc", "Zl", "Zp", "Cs"})
#: ... nor be, before its first '.', one of Windows' device names (any case): "CON.gif" opens
#: the console there, not a file.
_DEVICES = frozenset({"CON", "PRN", "AUX", "NUL", *(f"{port}{n}" for port in ("COM", "LPT") for n in range(1, 10))})


def _bad_character(char: str) -> bool:
    return char in _RESERVED or unicodedata.category(char) in _BAD_CATEGORIES


def stem_problem(text: str) -> str | None:
    """Why ``text`` cannot be a file's stem on every system — the reason, or None.

    The rule: 1 to :data:`MAX_STEM` characters (at most :data:`MAX_STEM_BYTES` bytes as
    UTF-8), none a control character (NUL, a newline, …) nor one of ``/ \\ : * ? " < > |``,
    no leading ``.`` (a hidden file; ``.`` and ``..`` are folders), no leading or trailing
    white space or trailing ``.`` (Windows drops those), and not one of Windows' device names
    (``CON``, ``NUL``, ``COM1``, … in any case) before its first ``.``."""
    if not isinstance(text, str) or not text:
        return "must not be empty"
    if len(text) > MAX_STEM:
        return f"must hold at most {MAX_STEM} characters (it holds {len(text)})"
    bad = next((char for char in text if _bad_character(char)), None)
    if bad is not None:
        return f"must not hold {bad!r} (no control characters, none of / \\ : * ? \" < > |)"
    if len(text.encode("utf-8")) > MAX_STEM_BYTES:
        return f"must hold at most {MAX_STEM_BYTES} bytes as UTF-8 (it holds {len(text.encode('utf-8'))})"
    if text[0] == ".":
        return "must not start with '.'"
    if text != text.strip() or text.endswith("."):
        return "must not start or end with white space, nor end with '.'"
    if text.split(".")[0].rstrip().upper() in _DEVICES:
        return f"must not be a device name of Windows ({text.split('.')[0].rstrip()!r}: CON, PRN, AUX, NUL, COM1-9, LPT1-9)"
    return None


def safe_stem(text: str) -> str:
    """``text`` as a file stem that stays inside its folder on every system: ``text`` itself
    when :func:`stem_problem` finds nothing wrong with it (what the scenario loader lets
    through), else with each forbidden character replaced by ``_``, cut to :data:`MAX_STEM`
    characters and :data:`MAX_STEM_BYTES` bytes, leading dots and white space and trailing
    dots and white space removed, a device name given a trailing ``_`` (``CON`` → ``CON_``)
    — ``"unnamed"`` if nothing is left. Every file name made
    from user text goes through it."""
    text = str(text)
    if stem_problem(text) is None:
        return text
    cleaned = "".join("_" if _bad_character(char) else char for char in text)[:MAX_STEM]
    while len(cleaned.encode("utf-8")) > MAX_STEM_BYTES:
        cleaned = cleaned[:-1]
    while cleaned != (trimmed := cleaned.strip().lstrip(".").rstrip(".")):
        cleaned = trimmed
    device, dot, rest = cleaned.partition(".")
    if device.rstrip().upper() in _DEVICES:
        cleaned = (device.rstrip() + "_" + dot + rest)[:MAX_STEM]
    return cleaned if stem_problem(cleaned) is None else "unnamed"
