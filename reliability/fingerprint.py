"""Content fingerprints: what a checkpoint is keyed by (issue 28).

:func:`fingerprint` hashes what an object *holds* -- every value of a dict, list or array, every
field of a dataclass -- never its ``repr`` (numpy shortens long arrays there, and an object's
default one is a memory address). Two runs whose study, model, plan or joint differ in any value
get different keys; the same run in another process gets the same one (no ``hash()``, whose
salt changes per process, and sets hashed in sorted order).

An object may say what identifies it with a ``__fingerprint__()`` method; a dataclass field
with ``metadata={"fingerprint": False}`` (a log of what ran, a cache) is left out.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path

import numpy as np

__all__ = ["fingerprint", "source_digest"]

#: The packages whose objects are hashed by their attributes when they are not dataclasses.
_OURS = ("reliability", "flexbarrier")


def _feed(h, obj, stack: set) -> None:
    if obj is None or isinstance(obj, (bool, int, str, bytes)):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
        return
    if isinstance(obj, float):
        h.update(f"float:{obj.hex() if math.isfinite(obj) else repr(obj)};".encode())
        return
    if isinstance(obj, np.generic):
        _feed(h, obj.item(), stack)
        return
    if isinstance(obj, np.ndarray):
        if obj.dtype == object:
            h.update(f"objarray{obj.shape};".encode())
            _feed(h, obj.tolist(), stack)
        else:
            a = np.ascontiguousarray(obj)
            h.update(f"array:{a.dtype.str}{a.shape};".encode())
            h.update(a.tobytes())
        return
    if isinstance(obj, Path):
        _feed(h, str(obj), stack)
        return
    if id(obj) in stack:           # a reference back to an object being hashed
        h.update(b"cycle;")
        return
    stack.add(id(obj))
    try:
        _feed_container(h, obj, stack)
    finally:
        stack.discard(id(obj))


def _feed_container(h, obj, stack: set) -> None:
    if isinstance(obj, dict):
        h.update(f"dict{len(obj)}{{".encode())
        for k, v in sorted(obj.items(), key=lambda kv: repr(kv[0])):
            _feed(h, k, stack)
            _feed(h, v, stack)
        h.update(b"}")
    elif isinstance(obj, (list, tuple)):
        h.update(f"{type(obj).__name__}{len(obj)}[".encode())
        for v in obj:
            _feed(h, v, stack)
        h.update(b"]")
    elif isinstance(obj, (set, frozenset)):
        parts = sorted(fingerprint(v) for v in obj)
        h.update(f"set{len(parts)}:{','.join(parts)};".encode())
    elif hasattr(obj, "__fingerprint__") and not isinstance(obj, type):
        h.update(f"{_name(type(obj))}<".encode())
        _feed(h, obj.__fingerprint__(), stack)
        h.update(b">")
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"{_name(type(obj))}(".encode())
        for f in dataclasses.fields(obj):
            if f.metadata.get("fingerprint", True):
                _feed(h, f.name, stack)
                _feed(h, getattr(obj, f.name), stack)
        h.update(b")")
    elif callable(obj) and hasattr(obj, "__qualname__"):      # a function, a class, a compiled kernel
        h.update(f"callable:{_name(obj)};".encode())
    elif type(obj).__module__.split(".")[0] in _OURS and hasattr(obj, "__dict__"):
        h.update(f"{_name(type(obj))}(".encode())
        _feed(h, {k: v for k, v in vars(obj).items()}, stack)
        h.update(b")")
    else:                          # a foreign object: its type, and its repr where that is not an address
        text = repr(obj)
        h.update(f"{_name(type(obj))}:{'' if ' at 0x' in text else text};".encode())


def _name(t) -> str:
    return f"{getattr(t, '__module__', '?')}.{getattr(t, '__qualname__', getattr(t, '__name__', '?'))}"


def fingerprint(obj) -> str:
    """The SHA-256 (hex) of what ``obj`` holds (see the module docstring)."""
    h = hashlib.sha256()
    _feed(h, obj, set())
    return h.hexdigest()


def source_digest(*packages: str) -> str:
    """The SHA-256 of the source files of the installed ``packages`` (their ``.py`` files, by path
    relative to the package): the version is 0.1.0 at every commit, the code is not."""
    import importlib.util
    h = hashlib.sha256()
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            h.update(f"{name}:missing;".encode())
            continue
        root = Path(list(spec.submodule_search_locations)[0])
        for path in sorted(root.rglob("*.py")):
            h.update(f"{name}/{path.relative_to(root).as_posix()}:".encode())
            h.update(path.read_bytes())
    return h.hexdigest()
