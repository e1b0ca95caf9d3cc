"""A checkpoint's plain parts read without torch: which activities a model knows, in milliseconds.

``snippet run`` / ``generate`` / ``batch`` / ``play`` with a label no model knows must say so at once, and
importing torch to learn it costs seconds. A checkpoint is ``torch.save``'s zip file; its ``data.pkl`` is a pickle
of plain data (the format tag, the config, the vocabulary, the training record) whose tensors are references to the
zip's other members. :func:`read_header` unpickles it with every tensor, storage and parameter replaced by a
placeholder, and refuses any other class than ``OrderedDict`` (so nothing a foreign pickle names is ever run).

This is a fast path, never the verdict on a file: whatever it cannot read (not a zip, another pickle, a class it does
not know, a format or version it does not expect) gives ``None``, and the caller loads the whole file
(:func:`generator.checkpoint.load_model`, :mod:`generator.weights`), whose errors say what is wrong with it.
"""

from __future__ import annotations

import collections
import os
import pickle
import stat
import zipfile
from pathlib import Path

from generator.errors import CheckpointError, GenerationError
from snippet import guard
from snippet.resources import shipped_models

FORMAT = "activity-snippets/generator"  # generator.checkpoint.FORMAT
VERSION = 1  # generator.checkpoint.VERSION
MAX_PICKLE_BYTES = 64 * 1024 * 1024  # the plain parts of a checkpoint are tens of kB; anything larger: let torch say

# what torch.save's pickle names for its tensors and storages: each becomes a placeholder, never the real thing
_TORCH_NAMES = {("torch._utils", "_rebuild_tensor_v2"), ("torch._utils", "_rebuild_parameter"),
                ("torch._utils", "_rebuild_tensor"), ("torch", "Size"), ("torch", "device")}


class _Placeholder:
    """What stands for a tensor, a storage or any torch object in the unpickled header."""

    def __init__(self, *args, **kwargs):
        pass


def _placeholder(*args, **kwargs) -> _Placeholder:
    return _Placeholder()


class _HeaderUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        if (module, name) in _TORCH_NAMES:
            return _placeholder
        if module == "torch" and name.endswith("Storage"):  # FloatStorage, LongStorage, ... (a persistent id's type)
            return _Placeholder
        raise pickle.UnpicklingError(f"{module}.{name} is not part of a checkpoint's header")

    def persistent_load(self, pid):  # a tensor's storage: a member of the zip, not read
        return _Placeholder()


def check_model_file(path: str | Path) -> None:
    """A model file must be there and be a regular file of a bounded size; else one :class:`CheckpointError` (the
    first checks of :func:`generator.checkpoint.read_checkpoint`, which a command can make before torch loads)."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"{path}: no such model file")
    if path.is_dir():
        raise CheckpointError(f"{path}: is a folder, not a model file")
    guard.regular_file(path, CheckpointError, limit=guard.MAX_DATA_BYTES)  # no device, no FIFO, a bounded size


def read_header(path: str | Path) -> dict | None:
    """``format``, ``version``, ``config``, ``vocabulary`` and ``training`` of the checkpoint at ``path``, its
    weights left out; ``None`` where it is not a checkpoint this reader can vouch for (module docstring)."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):  # a folder, a FIFO, a device: torch's loader words the error
            return None
        with zipfile.ZipFile(path) as archive:
            names = [n for n in archive.namelist() if n.endswith("/data.pkl") and n.count("/") == 1]
            if len(names) != 1 or archive.getinfo(names[0]).file_size > MAX_PICKLE_BYTES:
                return None
            data = _HeaderUnpickler(archive.open(names[0])).load()
    except Exception:  # noqa: BLE001 - anything at all: the torch loader is the one that explains it
        return None
    if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("version") != VERSION:
        return None
    header = {key: data.get(key) for key in ("format", "version", "config", "vocabulary", "training")}
    vocabulary = header["vocabulary"]
    if not isinstance(vocabulary, dict) or not isinstance(vocabulary.get("labels"), list) \
            or not all(isinstance(label, str) for label in vocabulary["labels"]):
        return None
    return header


def labels_of(path: str | Path) -> tuple[str, ...] | None:
    """The activity labels the checkpoint at ``path`` knows, in its vocabulary's order; ``None``: unknown here."""
    header = read_header(path)
    return None if header is None else tuple(header["vocabulary"]["labels"])


def shipped_model_for(label: str) -> Path | None:
    """The shipped model that knows ``label`` (the first by name, as
    :func:`generator.checkpoint.default_model_for` picks it), found without torch. An unknown label raises that
    function's own :class:`~generator.errors.GenerationError`, listing every shipped label; ``None`` where a
    shipped file cannot be read here (then the torch loader decides).

    >>> shipped_model_for("serve food").name
    'venues.pt'
    >>> shipped_model_for("juggle")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    generator.errors.GenerationError: unknown activity 'juggle'; the default models know: 'barber service', ...
    """
    known: list[str] = []
    for path in shipped_models():
        labels = labels_of(path)
        if labels is None:
            return None
        if label in labels:
            return path
        known.extend(labels)
    if not known:
        return None  # no shipped models: default_model_for says so
    raise unknown_activity(label, known)


def unknown_activity(label: str, known: list[str]) -> GenerationError:
    """The error of a label no shipped model knows (``known``: every shipped model's labels)."""
    return GenerationError(f"unknown activity {label!r}; the default models know: "
                           f"{', '.join(repr(x) for x in sorted(set(known)))}")

