"""Sampling without torch: the checkpoint reader gives torch's arrays and refuses code, the numpy forward pass is
torch's, and the numpy sampler draws torch's samples."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from generator.checkpoint import FORMAT, load_model, read_checkpoint, torch_model_of
from generator.errors import CheckpointError
from generator.inference import InferenceModel
from generator.sampling import Sampler
from generator.weights import read_weights

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "generator" / "models").glob("*.pt"))


@pytest.fixture(scope="module", params=[p.name for p in SHIPPED])
def shipped(request):
    return load_model(ROOT / "generator" / "models" / request.param)


def _same(a, b) -> bool:
    """Plain data equal, with numpy arrays for torch's tensors (same dtype, shape and values)."""
    if isinstance(b, torch.Tensor):
        return isinstance(a, np.ndarray) and a.dtype == b.numpy().dtype and np.array_equal(a, b.numpy())
    if isinstance(b, dict):
        return isinstance(a, dict) and list(a) == list(b) and all(_same(a[k], b[k]) for k in b)
    if isinstance(b, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_the_reader_gives_what_torch_load_gives(path):
    ours, torch_s = read_weights(path), read_checkpoint(path)
    assert set(ours["state_dict"]) == set(torch_s["state_dict"]) and len(ours["state_dict"]) > 50
    for name, tensor in torch_s["state_dict"].items():
        assert ours["state_dict"][name].dtype == np.float32 and np.array_equal(ours["state_dict"][name],
                                                                               tensor.numpy()), name
    assert _same(ours, torch_s)


def test_a_tensor_of_another_type_and_a_shared_view_are_read(tmp_path):
    base = torch.arange(12, dtype=torch.int64).reshape(3, 4)
    data = {"a": base, "b": base.t(), "c": base[1:, 2:], "d": torch.tensor([True, False]), "e": torch.zeros(0, 3),
            "f": torch.tensor(2.5, dtype=torch.float64)}
    torch.save(data, tmp_path / "x.pt")
    read = read_weights(tmp_path / "x.pt")
    assert _same(read, data)


class _System:
    def __init__(self, command: str):
        self.command = command

    def __reduce__(self):
        import os

        return (os.system, (self.command,))


def test_a_pickle_that_calls_os_system_is_refused_without_running_it(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.pt"
    torch.save({"format": FORMAT, "version": 1, "state_dict": {"x": _System(f"touch {marker}")}}, path)
    with pytest.raises(CheckpointError, match="refused without running them"):
        read_weights(path)
    with pytest.raises(CheckpointError, match="refused without running them"):
        load_model(path)
    assert not marker.exists()
    # torch's own weights_only reader refuses it too (the standard this reader keeps)
    with pytest.raises(CheckpointError, match="refused without running them"):
        read_checkpoint(path)
    assert not marker.exists()


@pytest.mark.parametrize("name", ["builtins.eval", "torch.load", "numpy.load", "torch._utils._rebuild_parameter"])
def test_any_other_name_is_refused(tmp_path, name):
    module, attribute = name.rsplit(".", 1)
    pickled = b"\x80\x02c" + f"{module}\n{attribute}\n".encode() + b")R."  # GLOBAL then a call with no arguments
    path = tmp_path / "m.pt"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("m/data.pkl", pickled)
    with pytest.raises(CheckpointError, match="refused without running them"):
        load_model(path)


def test_a_tensor_past_its_storage_is_damaged_not_read(tmp_path):
    path = tmp_path / "x.pt"
    torch.save({"x": torch.zeros(4)}, path)
    with zipfile.ZipFile(path) as archive:
        members = {info.filename: archive.read(info) for info in archive.infolist()}
    pkl = next(n for n in members if n.endswith("data.pkl"))
    stretched = members[pkl].replace(b"K\x04\x85", b"M\x00\x01\x85", 1)  # the size (4,) becomes (256,)
    assert stretched != members[pkl]
    members[pkl] = stretched
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(CheckpointError, match="a truncated or damaged checkpoint"):
        read_weights(path)


def test_a_repeated_view_and_a_compressed_storage_are_refused(tmp_path):
    """What torch.save never writes for weights, and could cost the memory of the machine: a view with more values
    than its storage (stride 0), a storage compressed in the archive."""
    torch.save({"x": torch.zeros(1).expand(1000)}, tmp_path / "view.pt")
    with pytest.raises(CheckpointError, match="holds more values than its storage"):
        read_weights(tmp_path / "view.pt")
    torch.save({"x": torch.zeros(1000)}, tmp_path / "x.pt")
    with zipfile.ZipFile(tmp_path / "x.pt") as archive, zipfile.ZipFile(tmp_path / "packed.pt", "w") as packed:
        for info in archive.infolist():
            packed.writestr(info.filename, archive.read(info), compress_type=zipfile.ZIP_DEFLATED
                            if "/data/" in info.filename else zipfile.ZIP_STORED)
    assert read_weights(tmp_path / "x.pt")["x"].shape == (1000,)
    with pytest.raises(CheckpointError, match="compressed"):
        read_weights(tmp_path / "packed.pt")


def test_the_numpy_modules_compute_what_torch_does(shipped):
    """Every part the sampler uses, on random inputs: the same numbers to float32 rounding (a GRU or LSTM gate
    order, a transposed weight or a missing bias would be off by far more)."""
    numpy_model, model = shipped.inference, shipped.model
    rng = np.random.default_rng(0)
    H = model.config.hidden
    h = rng.normal(size=(6, H)).astype(np.float32)
    source, target = np.array([0, 1, 2, 2, 5]), np.array([1, 0, 3, 4, 2])
    features = (rng.random((5, 2 * model.n_edge_categories)) < 0.1).astype(np.float32)
    query = rng.normal(size=(1, 1, 3 * H)).astype(np.float32)
    keys = rng.normal(size=(1, 4, H)).astype(np.float32)
    categories = np.array([0, 3, 1, 2])
    state = tuple(rng.normal(size=(1, H)).astype(np.float32) for _ in range(2))
    cases = [("edge_table", ()), ("propagate", (h, source, target, features)),
             ("propagate", (h, source[:0], target[:0], features[:0])), ("summarise", (h, np.zeros(6, np.int64), 1)),
             ("step", (h[:1], np.array([0]), state)), ("stop_logit", (h[:2],)), ("delete_node_keys", (keys,)),
             ("delete_node_scores_of", (query, keys)), ("delete_edge_keys_of", (h[:4], h[2:], categories)),
             ("delete_edge_table", (keys,)), ("delete_edge_scores_of", (query, keys)), ("add_node_scores", (query,)),
             ("new_node_state", (np.array(2), query[0, 0])), ("add_edge_keys_of", (h[:4], h[2:], categories)),
             ("add_edge_table", (keys,)), ("add_edge_scores_of", (query, keys)), ("node_states", (categories,))]
    for name, args in cases:
        ours = getattr(numpy_model, name)(*args)
        with torch.no_grad():
            theirs = getattr(model, name)(*_to_torch(args))
        for a, b in zip(_flat(ours), _flat(_to_numpy(theirs)), strict=True):
            assert a.shape == b.shape and a.dtype == np.float32, name
            np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5, err_msg=name)


def _flat(x):
    return [y for part in x for y in _flat(part)] if isinstance(x, tuple) else [x]


def _to_torch(x):
    if isinstance(x, tuple):
        return tuple(_to_torch(y) for y in x)
    return torch.tensor(x) if isinstance(x, np.ndarray) else x


def _to_numpy(x):
    if isinstance(x, tuple):
        return tuple(_to_numpy(y) for y in x)
    return x.numpy() if isinstance(x, torch.Tensor) else x


class TorchScores:
    """The torch model behind the numpy model's interface: every score of a sample computed by torch (the sampler
    before it ran on numpy), from the same decisions."""

    def __init__(self, model):
        self.model = model

    def __getattr__(self, name):
        attribute = getattr(self.model, name)
        if not callable(attribute) or name in ("vocabulary", "config", "rules"):
            return attribute

        def call(*args):
            with torch.inference_mode():
                return _to_numpy(attribute(*_to_torch(args)))

        return call


def _torch_sampler(trained, label: str, seed: int, restrict: bool) -> Sampler:
    sampler = Sampler(trained.inference, label, seed, restrict=restrict)
    sampler.model = TorchScores(trained.model)
    sampler._edge_table = sampler.model.edge_table()
    return sampler


@pytest.mark.parametrize("restrict", [True, False], ids=["restricted", "alone"])
def test_numpy_and_torch_sample_the_same_keyframes(shipped, restrict):
    labels = shipped.labels[::3] if len(shipped.labels) > 2 else shipped.labels
    for label in labels:
        for seed in range(2):
            ours = Sampler(shipped.inference, label, seed, restrict=restrict).sample(20)
            theirs = _torch_sampler(shipped, label, seed, restrict).sample(20)
            assert ours.keyframes == theirs.keyframes and ours.decisions == theirs.decisions, (label, seed)
            assert ours.stopped == theirs.stopped
            assert ours.log_probability == pytest.approx(theirs.log_probability, rel=1e-6), (label, seed)


def test_the_torch_model_of_a_loaded_checkpoint_has_its_weights(tiny_model_path):
    trained = load_model(tiny_model_path)
    assert isinstance(trained.inference, InferenceModel)
    again = torch_model_of(trained.inference).state_dict()
    for name, tensor in read_checkpoint(tiny_model_path)["state_dict"].items():
        assert torch.equal(again[name], tensor), name
    assert InferenceModel.of(trained.model).weights.keys() == trained.inference.weights.keys()


def test_generating_imports_no_torch(tmp_path):
    """`snippet generate` in a fresh interpreter: the keyframes are written and torch was never imported."""
    code = ("import sys; from app.cli import main; code = main(['generate', '--activity', 'serve food', '-o', "
            f"{str(tmp_path / 'k.json')!r}]); print(sys.modules.get('torch') is None, code)")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin",
                          "HOME": str(tmp_path), "OMP_NUM_THREADS": "1"}, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-2:] == ["True", "0"], done.stdout
    assert len(json.loads((tmp_path / "k.json").read_text())["keyframes"]) >= 1
