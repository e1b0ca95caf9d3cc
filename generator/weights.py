"""Reading a generator checkpoint without torch: ``torch.save``'s zip file unpickled into plain data and numpy arrays.

A checkpoint (:mod:`generator.checkpoint`) is a zip archive: ``<name>/data.pkl``, a pickle of plain data whose
tensors are calls of ``torch._utils._rebuild_tensor_v2`` on storages, and each storage's bytes as a member
``<name>/data/<key>`` (little-endian, say ``<name>/byteorder``). :func:`read_weights` unpickles ``data.pkl`` with
:class:`_WeightsUnpickler`, whose ``find_class`` knows exactly these names and maps each to a function of this
module:

- ``torch._utils._rebuild_tensor_v2`` → :func:`_rebuild_tensor` (a numpy array: the storage's bytes viewed with the
  tensor's offset, size and stride, bounds checked, then copied);
- ``torch.FloatStorage``, ``DoubleStorage``, ``HalfStorage``, ``LongStorage``, ``IntStorage``, ``ShortStorage``,
  ``CharStorage``, ``ByteStorage``, ``BoolStorage`` → the numpy dtype of a persistent id's storage;
- ``collections.OrderedDict`` → ``collections.OrderedDict`` (what a state dict is, and a tensor's empty hooks).

Anything else a pickle names — a function, a class, a module (``os.system``, ``builtins.eval``) — is refused before
anything of it runs, with :class:`~generator.errors.CheckpointError`'s "refused without running them" message: as
strict as ``torch.load(..., weights_only=True)`` (the project's standard), whose allow-list is a superset of this one.
Training and ``--resume`` keep ``torch.load`` (:func:`generator.checkpoint.read_checkpoint`).
"""

from __future__ import annotations

import collections
import math
import pickle
import zipfile
from pathlib import Path

import numpy as np

from generator.errors import CheckpointError

MAX_PICKLE_BYTES = 64 * 1024 * 1024  # the plain parts of a checkpoint are tens to hundreds of kB

# a storage class's name in a torch.save pickle -> the dtype of its bytes (little-endian)
STORAGES = {"FloatStorage": "<f4", "DoubleStorage": "<f8", "HalfStorage": "<f2", "LongStorage": "<i8",
            "IntStorage": "<i4", "ShortStorage": "<i2", "CharStorage": "i1", "ByteStorage": "u1", "BoolStorage": "?"}

REFUSED = ("not a generator checkpoint (it holds Python objects a checkpoint never contains; refused without "
           "running them)")


class _Refused(Exception):
    """A name the pickle asks for that a checkpoint never holds."""


class _Damaged(Exception):
    """A tensor or storage that does not fit its bytes."""


class _Storage:
    """A storage's dtype (what ``torch.<X>Storage`` stands for in a persistent id)."""

    __slots__ = ("dtype",)

    def __init__(self, dtype: str):
        self.dtype = np.dtype(dtype)


def _rebuild_tensor(storage, offset, size, stride, requires_grad=False, hooks=None, metadata=None) -> np.ndarray:
    """``torch._utils._rebuild_tensor_v2``'s arguments → a numpy array of the tensor's values (a copy)."""
    if not isinstance(storage, np.ndarray) or storage.ndim != 1:
        raise _Damaged("a tensor without its storage")
    if not (isinstance(offset, int) and isinstance(size, tuple) and isinstance(stride, tuple)
            and len(size) == len(stride) and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0
                                                  for x in (offset, *size, *stride))):
        raise _Damaged("a tensor of an unreadable shape")
    if any(x == 0 for x in size):
        return np.zeros(size, dtype=storage.dtype)
    if math.prod(size) > storage.size:  # a view repeating its storage's values (stride 0): never a weight
        raise _Damaged(f"a tensor of shape {size} holds more values than its storage of {storage.size}")
    last = offset + sum((n - 1) * s for n, s in zip(size, stride, strict=True))
    if last >= storage.size:
        raise _Damaged(f"a tensor of shape {size} reaches past its storage of {storage.size} values")
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=size,
                                           strides=tuple(s * storage.itemsize for s in stride), writeable=False)
    return np.array(view, dtype=storage.dtype.newbyteorder("="), copy=True)


class _WeightsUnpickler(pickle.Unpickler):
    def __init__(self, file, archive: zipfile.ZipFile, folder: str):
        super().__init__(file)
        self.archive, self.folder = archive, folder
        self.storages: dict[str, np.ndarray] = {}

    def find_class(self, module: str, name: str):
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if module == "torch" and name in STORAGES:
            return _Storage(STORAGES[name])
        raise _Refused(f"{module}.{name}")

    def persistent_load(self, pid):
        # ("storage", storage type, key, location, number of values): the member <folder>/data/<key>
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage" and isinstance(pid[1], _Storage)
                and isinstance(pid[2], str) and pid[2].isdigit() and isinstance(pid[4], int) and pid[4] >= 0):
            raise _Refused(f"a persistent id {str(pid)[:60]}")
        kind, key, count = pid[1], pid[2], pid[4]
        if key not in self.storages:
            member = f"{self.folder}/data/{key}"
            info = self.archive.getinfo(member)  # KeyError: no such member, a damaged file
            if info.compress_type != zipfile.ZIP_STORED:  # torch.save stores; a compressed member may be a bomb
                raise _Damaged(f"storage {key} is compressed")
            if info.file_size != count * kind.dtype.itemsize:
                raise _Damaged(f"storage {key} holds {info.file_size} bytes, not {count} values of {kind.dtype}")
            self.storages[key] = np.frombuffer(self.archive.read(member), dtype=kind.dtype)
        storage = self.storages[key]
        if storage.dtype != kind.dtype:
            raise _Damaged(f"storage {key} read as two types")
        return storage


def read_weights(path: str | Path) -> object:
    """The checkpoint at ``path`` unpickled with its tensors as numpy arrays (module docstring); one
    :class:`CheckpointError` for anything that is not such a file: refused names, a damaged or truncated archive,
    a file that is not a zip at all."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            zipped = f.read(4) == b"PK\x03\x04"
        with zipfile.ZipFile(path) as archive:
            names = [n for n in archive.namelist() if n.endswith("/data.pkl") and n.count("/") == 1]
            if len(names) != 1:
                raise _Damaged("no data.pkl" if not names else "two data.pkl")
            folder = names[0].split("/")[0]
            info = archive.getinfo(names[0])
            if info.file_size > MAX_PICKLE_BYTES or info.compress_type != zipfile.ZIP_STORED:
                raise _Damaged(f"a data.pkl of {info.file_size} bytes, compress type {info.compress_type}")
            if f"{folder}/byteorder" in archive.namelist():
                order = archive.read(f"{folder}/byteorder")
                if order != b"little":
                    raise _Damaged(f"byte order {order[:20]!r}")
            with archive.open(names[0]) as pickled:
                return _WeightsUnpickler(pickled, archive, folder).load()
    except _Refused:
        raise CheckpointError(f"{path}: {REFUSED}") from None
    except zipfile.BadZipFile as error:
        what = "a truncated or damaged checkpoint" if zipped else "not a generator checkpoint"
        detail = str(error) if zipped else "not a torch.save zip archive"
        raise CheckpointError(f"{path}: {what} ({detail[:160]})") from None
    except Exception as error:  # noqa: BLE001 - a damaged archive or pickle fails in any way (EOFError, KeyError, ...)
        detail = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise CheckpointError(f"{path}: a truncated or damaged checkpoint ({detail[:160]})") from None
