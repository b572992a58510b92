"""Save and load results as one ``.npz`` archive: the arrays, plus a JSON document for the rest.

The JSON document (entry ``__adpkit__`` of the archive) is a tree of plain values in which

- an array is ``{"__array__": key}`` (its data is the archive entry ``key``);
- a tuple ``{"__tuple__": [...]}``, a dict with non-string keys ``{"__items__": [[k, v], ...]}``;
- an enum member ``{"__enum__": "module:Class", "name": ...}``;
- a class or a module-level function ``{"__ref__": "module:qualname"}``;
- any other object ``{"__object__": "module:Class", "state": {...}}``, its ``__getstate__()``
  (for dataclasses and plain classes, the instance ``__dict__``), restored without calling
  ``__init__``, exactly as unpickling restores it.

Lambdas, local functions, generators and open handles cannot be written: the error names the
attribute path. Loading imports the recorded modules: adpkit's own always, others only when
allowed (see :func:`adpkit.load`). The archive is written to a temporary file and renamed into
place, so a killed process never leaves a truncated file under the final name.
"""

from __future__ import annotations

import enum
import importlib
import json
import os
import tempfile
import types
from pathlib import Path
from typing import Any

import numpy as np

from adpkit.errors import SerializationError

FORMAT = "adpkit-solution/1"
_META = "__adpkit__"


def _qualified(obj: Any) -> str:
    return f"{obj.__module__}:{obj.__qualname__}"


class _Encoder:
    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}

    def encode(self, obj: Any, where: str) -> Any:
        if obj is None or isinstance(obj, bool | str):
            return obj
        if isinstance(obj, int | float) and not isinstance(obj, enum.Enum):
            return obj
        if isinstance(obj, np.generic):
            return self.encode(obj.item(), where)
        if isinstance(obj, np.ndarray):
            if obj.dtype == object:
                raise SerializationError(f"{where}: object arrays cannot be saved")
            key = f"a{len(self.arrays)}"
            self.arrays[key] = obj
            return {"__array__": key}
        if isinstance(obj, enum.Enum):
            return {"__enum__": _qualified(type(obj)), "name": obj.name}
        if isinstance(obj, tuple):
            return {"__tuple__": [self.encode(v, f"{where}[{i}]") for i, v in enumerate(obj)]}
        if isinstance(obj, list):
            return [self.encode(v, f"{where}[{i}]") for i, v in enumerate(obj)]
        if isinstance(obj, dict):
            if all(isinstance(k, str) and not k.startswith("__") for k in obj):
                return {k: self.encode(v, f"{where}.{k}") for k, v in obj.items()}
            return {"__items__": [[self.encode(k, where), self.encode(v, f"{where}[{k!r}]")]
                                  for k, v in obj.items()]}
        if isinstance(obj, type | types.FunctionType | types.BuiltinFunctionType):
            name = getattr(obj, "__qualname__", "")
            if "<" in name:  # <lambda>, <locals>
                raise SerializationError(
                    f"{where}: {name!r} is a lambda or a local function and cannot be saved; "
                    "use a module-level function or a class"
                )
            return {"__ref__": _qualified(obj)}
        if isinstance(obj, types.ModuleType | types.GeneratorType | types.MethodType):
            raise SerializationError(f"{where}: a {type(obj).__name__} cannot be saved")
        cls = type(obj)
        if "<" in cls.__qualname__:
            raise SerializationError(f"{where}: instances of local class {cls.__qualname__!r} "
                                     "cannot be saved")
        getstate = getattr(obj, "__getstate__", None)
        state = getstate() if getstate is not None else None
        if state is None and hasattr(obj, "__dict__"):
            state = vars(obj)
        if not isinstance(state, dict):
            raise SerializationError(
                f"{where}: a {cls.__name__} has no dict state (__slots__ or a C type) and "
                "cannot be saved"
            )
        return {
            "__object__": _qualified(cls),
            "state": {k: self.encode(v, f"{where}.{k}") for k, v in state.items()},
        }


class _Decoder:
    def __init__(self, arrays: Any, allow: tuple[str, ...]) -> None:
        self.arrays = arrays
        self.allow = ("adpkit",) + tuple(allow)

    def resolve(self, ref: str) -> Any:
        module, _, qualname = ref.partition(":")
        top = module.split(".", 1)[0]
        if top not in self.allow:
            raise SerializationError(
                f"the file refers to {ref!r} from module {module!r}; loading imports it, so it "
                f"must be allowed: adpkit.load(path, allow=({top!r},))"
            )
        try:
            obj: Any = importlib.import_module(module)
            for part in qualname.split("."):
                obj = getattr(obj, part)
        except (ImportError, AttributeError) as exc:
            raise SerializationError(f"cannot find {ref!r} to load it: {exc}") from exc
        return obj

    def decode(self, node: Any) -> Any:
        if isinstance(node, list):
            return [self.decode(v) for v in node]
        if not isinstance(node, dict):
            return node
        if "__array__" in node:
            return np.array(self.arrays[node["__array__"]])
        if "__tuple__" in node:
            return tuple(self.decode(v) for v in node["__tuple__"])
        if "__items__" in node:
            return {self._key(self.decode(k)): self.decode(v) for k, v in node["__items__"]}
        if "__enum__" in node:
            return self.resolve(node["__enum__"])[node["name"]]
        if "__ref__" in node:
            return self.resolve(node["__ref__"])
        if "__object__" in node:
            cls = self.resolve(node["__object__"])
            obj = cls.__new__(cls)
            state = {k: self.decode(v) for k, v in node["state"].items()}
            setstate = getattr(obj, "__setstate__", None)
            if setstate is not None:
                setstate(state)
            else:
                obj.__dict__.update(state)
            return obj
        return {k: self.decode(v) for k, v in node.items()}

    @staticmethod
    def _key(k: Any) -> Any:
        return tuple(k) if isinstance(k, list) else k


def save_object(obj: Any, path: str | os.PathLike[str]) -> None:
    """Write ``obj`` to ``path`` (``.npz`` appended if missing), atomically."""
    enc = _Encoder()
    tree = enc.encode(obj, type(obj).__name__)
    meta = json.dumps({"format": FORMAT, "object": tree})
    target = Path(path)
    if target.suffix != ".npz":
        target = target.with_name(target.name + ".npz")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, allow_pickle=False, **{_META: np.array(meta)}, **enc.arrays)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_object(path: str | os.PathLike[str], allow: tuple[str, ...] = ()) -> Any:
    """Read an object written by :func:`save_object`."""
    target = Path(path)
    if not target.exists() and target.suffix != ".npz":
        target = target.with_name(target.name + ".npz")
    try:
        with np.load(target, allow_pickle=False) as archive:
            meta = json.loads(str(archive[_META]))
            arrays = {k: archive[k] for k in archive.files if k != _META}
    except (OSError, KeyError, ValueError) as exc:
        raise SerializationError(f"{path} is not a file written by Solution.save: {exc}") from exc
    if meta.get("format") != FORMAT:
        raise SerializationError(f"{path}: unknown format {meta.get('format')!r}")
    return _Decoder(arrays, tuple(allow)).decode(meta["object"])
