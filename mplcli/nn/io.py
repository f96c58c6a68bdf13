"""Saving and loading networks: weights in ``.npz``, everything else in ``.json``.

``save_network(net, "model")`` writes ``model.json`` and ``model.npz``. The JSON holds the
format version, architecture (layer sizes and activations), the input and output
normalization, the sha256 of the training data and of the weights file. Loading checks all of
it: a missing file, unreadable JSON, wrong shapes or a weights file that does not match its
hash each raise an :class:`~mplcli.errors.MplcliError` naming the file.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError
from mplcli.nn.network import Architecture, Network
from mplcli.nn.normalize import MinMaxMap

FloatArray = NDArray[np.float64]

FORMAT = "mplcli-nn"
FORMAT_VERSION = 1


def data_hash(x: FloatArray, y: FloatArray) -> str:
    """sha256 (hex) of training data: shapes and float64 bytes of inputs and targets."""
    h = hashlib.sha256()
    for arr in (x, y):
        a = np.ascontiguousarray(arr, dtype=np.float64)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def model_paths(path: str | Path) -> tuple[Path, Path]:
    """``(json_path, npz_path)`` for a model path given with or without a suffix."""
    p = Path(path)
    if p.suffix in (".json", ".npz"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".json"), p.with_name(p.name + ".npz")


def save_network(net: Network, path: str | Path) -> tuple[Path, Path]:
    """Write ``net`` to ``<path>.json`` and ``<path>.npz``; return both paths."""
    json_path, npz_path = model_paths(path)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    with npz_path.open("wb") as fh:
        np.savez(fh, params=np.asarray(net.params))
    meta: dict[str, Any] = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "architecture": net.architecture.to_dict(),
        "n_params": net.architecture.n_params,
        "input_normalization": net.input_map.to_dict(),
        "output_normalization": net.output_map.to_dict(),
        "training_data_sha256": net.data_sha256,
        "weights_file": npz_path.name,
        "weights_sha256": hashlib.sha256(npz_path.read_bytes()).hexdigest(),
    }
    json_path.write_text(json.dumps(meta, indent=2) + "\n")
    return json_path, npz_path


def load_network(path: str | Path) -> Network:
    """Read a network written by :func:`save_network`.

    Raises
    ------
    MplcliError
        If either file is missing or unreadable, or their contents disagree.
    """
    json_path, _ = model_paths(path)
    meta = _read_json(json_path)
    if meta.get("format") != FORMAT or meta.get("version") != FORMAT_VERSION:
        raise MplcliError(
            f"{json_path}: not an mplcli network file (expected format {FORMAT!r} version "
            f"{FORMAT_VERSION}, got {meta.get('format')!r} version {meta.get('version')!r})"
        )
    try:
        arch = Architecture.from_dict(meta["architecture"])
        input_map = MinMaxMap.from_dict(meta["input_normalization"])
        output_map = MinMaxMap.from_dict(meta["output_normalization"])
        npz_path = json_path.with_name(str(meta["weights_file"]))
        weights_sha = str(meta["weights_sha256"])
        data_sha = str(meta["training_data_sha256"])
    except KeyError as exc:
        raise MplcliError(f"{json_path}: missing entry {exc}") from None
    except MplcliError as exc:
        raise MplcliError(f"{json_path}: {exc}") from None
    params = _read_params(npz_path, weights_sha)
    if params.shape != (arch.n_params,):
        raise MplcliError(
            f"{npz_path}: holds {params.shape} parameters but the architecture in "
            f"{json_path.name} (sizes {arch.sizes}) needs ({arch.n_params},)"
        )
    try:
        return Network(arch, params, input_map, output_map, data_sha)
    except MplcliError as exc:
        raise MplcliError(f"{json_path}: {exc}") from None


def _read_json(json_path: Path) -> dict[str, Any]:
    try:
        meta = json.loads(json_path.read_text())
    except FileNotFoundError:
        raise MplcliError(f"{json_path}: network file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MplcliError(f"{json_path}: cannot read network file ({exc})") from None
    if not isinstance(meta, dict):
        raise MplcliError(f"{json_path}: expected a JSON object")
    return meta


def _read_params(npz_path: Path, expected_sha: str) -> FloatArray:
    try:
        raw = npz_path.read_bytes()
    except FileNotFoundError:
        raise MplcliError(f"{npz_path}: weights file not found") from None
    except OSError as exc:
        raise MplcliError(f"{npz_path}: cannot read weights ({exc})") from None
    if hashlib.sha256(raw).hexdigest() != expected_sha:
        raise MplcliError(f"{npz_path}: weights file does not match the hash in its JSON")
    try:
        with np.load(npz_path, allow_pickle=False) as data:
            params = np.asarray(data["params"], dtype=np.float64)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise MplcliError(f"{npz_path}: cannot read weights ({exc})") from None
    return params
