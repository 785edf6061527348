"""Generated C code for the functions a planner step evaluates, compiled once and cached.

CasADi evaluates an ``SX`` function in its virtual machine, one instruction at a time;
the same function written out as C (``casadi.CodeGenerator``) and compiled with the
system compiler runs several times faster (the linearisation at 8 participants:
0.95 → 0.15 ms, docs/performance.md). Compiling is slow — seconds to minutes per problem,
growing with the participant slots — so it happens once per machine: the shared library
goes into the user's cache folder (:func:`cache_dir`) under a key of everything that
decides its content (:func:`key`), and later runs load it with ``casadi.external`` in
milliseconds.

What is generated: the numeric functions of :class:`~react_mpc.ocp.problem.AvoidanceProblem`
(:data:`~react_mpc.ocp.problem.GENERATED`: the QP's linearisation, the constraint
values, the stage rows and the dynamics rollout). The QP solvers (HPIPM through
``casadi.conic``, OSQP) and IPOPT (``nlpsol``) are compiled libraries already and stay
as they are.

Where there is no compiler, or compiling or loading fails, CasADi's virtual machine
evaluates the function instead, after one logged line saying so: the generated code is
the same arithmetic in the same order (compiled without ``-ffast-math`` and with
``-ffp-contract=off``, so no fused multiply-add reorders a rounding), and the plans of the
two paths are identical (``tests/ocp/test_codegen.py``).

Hashing a serialisation costs about a second for the largest problem, so a library is
also found by its recipe (:func:`recipe_key`): what the function was built from — the
caller's description of it (the problem's parameters and size) and every source file of
the package — under which the cache keeps the full key in a small index file. A later run
with the same sources and parameters finds its libraries without serialising anything; a
change of either misses the index and falls back to the full key, so the index can be
stale only in the name of a library that still exists under its full key.

Writes to the cache are atomic: the compiler writes a temporary file in the cache folder,
which :func:`os.replace` renames to its key's name, so a reader sees a whole library or
none; two processes building the same key at once serialise on a lock file (POSIX), and
without one both compile and the last rename wins with the same content.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import threading
from functools import lru_cache
from pathlib import Path

import casadi as ca

_log = logging.getLogger(__name__)

#: How a planner evaluates its problems: "off" CasADi's virtual machine; "load" generated
#: code where the cache holds it (never compiles); "build" compiles what the cache lacks.
MODES = ("off", "load", "build")

#: The environment variable that overrides the cache folder.
CACHE_VARIABLE = "REACT_MPC_CACHE"

#: Compiler flags, part of the key. -O1: measured on the 1-participant linearisation,
#: -O2 compiled in 23.6 s for a 4 % faster function than -O1's 12.6 s (-O0: 4.9 s, but only
#: half the speed-up). No -ffast-math and no contraction into fused multiply-adds: the
#: compiled function rounds exactly as the virtual machine does, so plans do not change.
FLAGS = ("-O1", "-fPIC", "-shared", "-ffp-contract=off")

#: The compiler's time limit [s]: the 32-participant linearisation takes minutes; a
#: compiler that hangs beyond this is a failed build (the virtual machine takes over).
COMPILE_TIMEOUT = 3600.0

_lock = threading.Lock()  # one build or load at a time in this process
_counts = {"compiled": 0, "loaded": 0}
_noticed: set[str] = set()


def cache_dir() -> Path:
    """The folder of the compiled libraries: ``$REACT_MPC_CACHE`` if set, else
    ``$XDG_CACHE_HOME/react-mpc`` or ``~/.cache/react-mpc``."""
    own = os.environ.get(CACHE_VARIABLE)
    if own:
        return Path(own).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "react-mpc"


def counts() -> dict[str, int]:
    """Libraries compiled and loaded by this process (the tests check ``step`` does neither)."""
    return dict(_counts)


@lru_cache(maxsize=None)
def _compiler_of(name: str) -> tuple[str, str] | None:
    """(path, version line) of the C compiler ``name``, or None if it does not run."""
    path = shutil.which(name)
    if path is None:
        return None
    try:
        version = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return path, (version.stdout.splitlines() or [""])[0]


def compiler() -> tuple[str, str] | None:
    """The C compiler: ``$CC`` if set, else ``gcc`` or ``cc`` on the PATH; None if none runs."""
    own = os.environ.get("CC")
    for name in ([own] if own else ["gcc", "cc"]):
        found = _compiler_of(name)
        if found is not None:
            return found
    return None


def key(function: ca.Function, compiler_id: tuple[str, str]) -> str:
    """The cache key: a hash of the function's serialisation (its whole expression graph),
    CasADi's version, the compiler and its flags, and the machine's architecture."""
    digest = hashlib.sha256()
    for part in (ca.__version__, platform.machine(), *compiler_id, *FLAGS):
        digest.update(part.encode() + b"\0")
    digest.update(function.serialize().encode())
    return digest.hexdigest()[:32]


@lru_cache(maxsize=1)
def _sources_digest() -> str:
    """A hash of every Python source of the package (the code that builds the functions)."""
    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def recipe_key(function: ca.Function, recipe: str, compiler_id: tuple[str, str]) -> str:
    """The index key of ``function`` built from ``recipe`` (a full description of its
    inputs, e.g. the problem's parameters and size) by this package's sources."""
    digest = hashlib.sha256()
    for part in (ca.__version__, platform.machine(), *compiler_id, *FLAGS, _sources_digest(), function.name(), recipe):
        digest.update(part.encode() + b"\0")
    return digest.hexdigest()[:32]


def _write_atomically(path: Path, text: str) -> None:
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(handle, "w") as out:
            out.write(text)
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def _library(function: ca.Function, found: tuple[str, str], folder: Path, recipe: str | None) -> Path:
    """The library's path: through the recipe's index entry if it names one that exists,
    else from the full key (the index entry written for next time)."""
    index = None if recipe is None else folder / "index" / recipe_key(function, recipe, found)
    if index is not None and index.is_file():
        named = folder / index.read_text().strip()
        if named.parent == folder and named.is_file():
            return named
    target = folder / f"{function.name()}-{key(function, found)}.so"
    if index is not None and target.exists():
        try:  # best effort: a read-only cache still serves its libraries by their full keys
            index.parent.mkdir(parents=True, exist_ok=True)
            _write_atomically(index, target.name)
        except OSError:
            pass
    return target


def notice(message: str, once: str | None = None) -> None:
    """Log ``message`` once per process for its kind ``once`` (default: the message itself):
    a missing compiler, a cache without the code, a compiler that fails are said in one
    line each, not once per function."""
    kind = message if once is None else once
    if kind not in _noticed:
        _noticed.add(kind)
        _log.warning(message)


@contextlib.contextmanager
def _file_lock(path: Path):
    """An exclusive lock on ``path`` across processes (POSIX ``flock``; elsewhere none —
    the atomic rename alone keeps the cache whole)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _compile(function: ca.Function, target: Path, compiler_path: str) -> None:
    """Generate ``function``'s C code and compile it into ``target``, atomically."""
    with tempfile.TemporaryDirectory(prefix="react-mpc-codegen-") as work:
        source = f"{function.name()}.c"
        generator = ca.CodeGenerator(source, {"with_header": False})
        generator.add(function)
        generator.generate(work + os.sep)
        handle, temporary = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=".tmp", dir=target.parent)
        os.close(handle)
        try:
            subprocess.run([compiler_path, *FLAGS, os.path.join(work, source), "-o", temporary, "-lm"],
                           capture_output=True, text=True, timeout=COMPILE_TIMEOUT, check=True)
            os.replace(temporary, target)
        finally:
            if os.path.exists(temporary):
                os.unlink(temporary)
    _counts["compiled"] += 1


def _matches(loaded: ca.Function, function: ca.Function) -> bool:
    """The library's function has the original's inputs and outputs, sparsity included."""
    if (loaded.n_in(), loaded.n_out()) != (function.n_in(), function.n_out()):
        return False
    return (all(loaded.sparsity_in(i) == function.sparsity_in(i) for i in range(function.n_in()))
            and all(loaded.sparsity_out(i) == function.sparsity_out(i) for i in range(function.n_out())))


def generated(function: ca.Function, mode: str, label: str = "", recipe: str | None = None) -> ca.Function | None:
    """``function`` as generated code: loaded from the cache, compiled into it first when
    ``mode`` is "build"; None where the virtual machine is to evaluate it instead (mode
    "off", no compiler, the cache lacks it in mode "load", or compiling or loading failed —
    each said once in the log). ``label`` names the function in those lines; ``recipe``,
    a full description of what it was built from, lets a later run find it without
    hashing its serialisation (see the module's notes)."""
    if mode not in MODES:
        raise ValueError(f"codegen must be one of {', '.join(MODES)}, got {mode!r}")
    if mode == "off":
        return None
    found = compiler()
    if found is None:
        notice("no C compiler found (gcc or cc on the PATH, or $CC): CasADi's virtual machine evaluates the "
               "problems (the same plans, slower)")
        return None
    label = label or function.name()
    folder = cache_dir()
    with _lock:
        try:
            target = _library(function, found, folder, recipe)
            if not target.exists():
                if mode == "load":
                    notice(f"generated code for {label} (and perhaps more) is not in {folder}: the virtual machine "
                           "evaluates what is missing (run 'react-mpc build' to compile it once)", f"missing {folder}")
                    return None
                folder.mkdir(parents=True, exist_ok=True)
                with _file_lock(folder / f".{target.stem}.lock"):
                    if not target.exists():  # another process may have built it while this one waited
                        _log.info("compiling %s into %s", label, target)
                        _compile(function, target, found[0])
                _library(function, found, folder, recipe)  # its index entry
            loaded = ca.external(function.name(), str(target))
            if not _matches(loaded, function):
                notice(f"the library {target} does not match {label}: the virtual machine evaluates it")
                return None
            _counts["loaded"] += 1
            return loaded
        except subprocess.CalledProcessError as error:
            last = (error.stderr or "").strip().splitlines()[-1:] or ["no message"]
            notice(f"compiling {label} failed ({found[0]}: {last[0]}): the virtual machine evaluates what does "
                   "not compile", f"failed {found[0]}")
            return None
        except (OSError, RuntimeError, subprocess.SubprocessError) as error:
            notice(f"generated code for {label} unavailable ({type(error).__name__}: "
                   f"{' '.join(str(error).split())[:200]}): the virtual machine evaluates it")
            return None
