"""Checkpoint schema: ``model.json`` + ``model.safetensors``, validated before allocation.

A checkpoint is two files in a run folder (DESIGN.md, "Run directories"):

* ``model.safetensors``: the frozen network's tensors (``net.*``), the retrained heads
  (``bound.coef``, shape (n_features, n_joints), float64) and the input normalisation
  (``input.mean``, ``input.std``, shape (n_muscles,), float64). Its header metadata holds
  ``emgdz.core``: a JSON copy of every field of ``model.json`` that inference depends on
  (architecture, channel order, fs, delay, normalisation, bounds), so the weights file
  carries its own channel order.
* ``model.json``: the same core fields, free-form ``info``, the ``format`` and
  ``weights_sha256`` (SHA-256 of the whole ``model.safetensors``).

Loading (:func:`read_checkpoint`) checks, in this order and before any tensor is
allocated: the JSON schema (known format version, known family, sizes within caps, finite
positive L_B*, delay and window within their ranges, a duplicate-free muscle list,
finite normalisation with std > 0); the weights file size against the size the schema
implies; its SHA-256; its header (every tensor's name, dtype, shape and byte range); and
that the core copy in the weights equals ``model.json``. Only then are the tensors read,
and each is checked to be finite. Every failure raises :class:`CheckpointError` whose
message is one line naming the file and the field.

Format versions
---------------
``emgdz-model/2`` (current): adds ``weights_sha256`` and the ``emgdz.core`` copy.
``emgdz-model/1`` (no checksum) is refused with a message to retrain: without the
checksum a corrupted or edited file cannot be told from a good one. Any other value of
``format`` is refused as unknown.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from dataclasses import fields
from pathlib import Path
from typing import Any

from emgdz._core.errors import EMGFileError
from emgdz.bound import P_B_STAR
from emgdz.bound.retrain import R_RULES
from emgdz.bound.thresholds import THRESHOLDS
from emgdz.data.schema import ENVELOPE_KINDS
from emgdz.models.config import MODEL_NAMES, ModelConfig
from emgdz.models.windows import lag_samples

FORMAT = "emgdz-model/2"
OLD_FORMATS = {"emgdz-model/1": "it has no SHA-256 of its weights; retrain the model with "
                                "this version of emgdz"}

#: Caps of the schema (a crafted file must not make the loader allocate gigabytes).
MAX_HIDDEN = 1024
MAX_MUSCLES = 64
MAX_JOINTS = 8
MAX_DELAY_S = 0.5           # electromechanical delays are 10-150 ms (facts §2: 0.1 s)
MAX_WINDOW_S = 2.0
MAX_FS = 10_000.0
L_B_RANGE = (1e-6, 500.0)   # N·m; |τ_h| of the arm is below ~100 N·m
MAX_JSON_BYTES = 8 << 20
MAX_HEADER_BYTES = 1 << 20

_DTYPES = {"F32": 4, "F64": 8}
_CORE_KEY = "emgdz.core"
_CORE_FIELDS = ("config", "envelope", "muscles", "joints", "fs", "delay_samples",
                "window_samples", "normalisation", "n_features", "bounds", "threshold")
_BOUND_FIELDS = ("l_b_star", "k_star", "C", "R", "delta", "lr", "n", "train_mae", "t_dz")


class CheckpointError(EMGFileError, ValueError):
    """A checkpoint file is missing, corrupted, or fails its schema.

    ``str(err)`` is one line: ``<file>: <field>: <reason>``.
    """

    def __init__(self, path: str | Path, field: str, reason: str):
        self.field = field
        super().__init__(path, f"{field}: {reason}")


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def core_of(meta: dict) -> dict:
    """The fields of a ``model.json`` document that inference depends on."""
    return {k: meta[k] for k in _CORE_FIELDS}


# --- the JSON schema ---------------------------------------------------------------------
class _Checker:
    def __init__(self, path: Path):
        self.path = path

    def fail(self, field: str, reason: str) -> CheckpointError:
        return CheckpointError(self.path, field, reason)

    def get(self, d: dict, key: str, prefix: str = "") -> Any:
        if not isinstance(d, dict) or key not in d:
            raise self.fail(prefix + key, "missing")
        return d[key]

    def number(self, field: str, v: Any, lo: float, hi: float, *, integer: bool = False,
               lo_open: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(field, f"must be a number, got {v!r}")
        if integer and (not isinstance(v, int) and not float(v).is_integer()):
            raise self.fail(field, f"must be an integer, got {v!r}")
        if not math.isfinite(v):
            raise self.fail(field, f"must be finite, got {v!r}")
        if v < lo or v > hi or (lo_open and v == lo):
            lb = "(" if lo_open else "["
            raise self.fail(field, f"{v!r} is outside the allowed range {lb}{lo}, {hi}]")
        return int(v) if integer else float(v)

    def names(self, field: str, v: Any, cap: int) -> list[str]:
        if not isinstance(v, list) or not v or not all(isinstance(s, str) and s for s in v):
            raise self.fail(field, "must be a non-empty list of names")
        if len(v) > cap:
            raise self.fail(field, f"has {len(v)} entries; at most {cap} are allowed")
        dup = sorted({s for s in v if v.count(s) > 1})
        if dup:
            raise self.fail(field, f"duplicated name(s) {dup}")
        return list(v)


def validate_meta(meta: Any, path: Path) -> ModelConfig:
    """Validate a ``model.json`` document; return the :class:`ModelConfig` it describes.

    Parameters
    ----------
    meta : object
        The parsed ``model.json``.
    path : Path
        Its file, named in the errors.

    Returns
    -------
    ModelConfig

    Raises
    ------
    CheckpointError
        Naming the first bad field (the fields are checked in document order: format,
        weights, config, envelope, layout, normalisation, bounds and threshold, info).
        Allocates nothing sized by the document.
    """
    c = _Checker(path)
    if not isinstance(meta, dict):
        raise c.fail("(document)", "must be a JSON object")
    _check_format(c, meta)
    cfg_d = _check_config(c, meta)
    env = c.get(meta, "envelope")
    if env not in ENVELOPE_KINDS:
        raise c.fail("envelope", f"{env!r} must be one of {list(ENVELOPE_KINDS)}")
    values: dict[str, Any] = {k: int(v) if k in ("hidden", "max_epochs", "patience",
                                                 "batch_size", "max_steps") else v
                              for k, v in cfg_d.items()}    # each value checked above
    cfg = ModelConfig(**values)
    muscles, joints = _check_layout(c, meta, cfg, float(cfg_d["delay"]),
                                    float(cfg_d["window"]))
    _check_normalisation(c, meta, muscles)
    _check_bounds(c, meta, cfg, joints)
    info = meta.get("info", {})
    if not isinstance(info, dict):
        raise c.fail("info", "must be an object")
    return cfg


def _check_format(c: _Checker, meta: dict) -> None:
    """``format`` (this emgdz's) and ``weights_sha256`` (64 lowercase hex digits)."""
    fmt = c.get(meta, "format")
    if fmt in OLD_FORMATS:
        raise c.fail("format", f"{fmt!r} is no longer supported: {OLD_FORMATS[fmt]}")
    if fmt != FORMAT:
        raise c.fail("format", f"unknown checkpoint format {fmt!r}; this emgdz reads "
                               f"{FORMAT!r}")
    sha = c.get(meta, "weights_sha256")
    if not (isinstance(sha, str) and len(sha) == 64
            and all(ch in "0123456789abcdef" for ch in sha)):
        raise c.fail("weights_sha256", "must be 64 lowercase hex digits")


def _check_config(c: _Checker, meta: dict) -> dict:
    """``config``: exactly the keys of :class:`ModelConfig`, each in its range."""
    cfg_d = c.get(meta, "config")
    if not isinstance(cfg_d, dict):
        raise c.fail("config", "must be an object")
    known = {f.name for f in fields(ModelConfig)}
    unknown = sorted(set(cfg_d) - known)
    if unknown:
        raise c.fail("config", f"unknown key(s) {unknown}")
    missing = sorted(known - set(cfg_d))
    if missing:
        raise c.fail("config", f"missing key(s) {missing}")
    fam = cfg_d["family"]
    if fam not in MODEL_NAMES:
        raise c.fail("config.family", f"unknown family {fam!r}; valid: {list(MODEL_NAMES)}")
    c.number("config.hidden", cfg_d["hidden"], 1, MAX_HIDDEN, integer=True)
    c.number("config.delay", cfg_d["delay"], 0.0, MAX_DELAY_S)
    c.number("config.window", cfg_d["window"], 0.0, MAX_WINDOW_S, lo_open=True)
    for k in ("max_epochs", "patience", "batch_size", "max_steps"):
        c.number(f"config.{k}", cfg_d[k], 0 if k == "patience" else 1, 1e9, integer=True)
    c.number("config.lr", cfg_d["lr"], 0.0, 10.0, lo_open=True)
    c.number("config.weight_decay", cfg_d["weight_decay"], 0.0, 10.0)
    c.number("config.delta", cfg_d["delta"], 0.0, 1.0, lo_open=True)
    if cfg_d["stop"] not in ("first", "min"):
        raise c.fail("config.stop", f"{cfg_d['stop']!r} must be 'first' or 'min'")
    if cfg_d["causal_delay"] != "auto":
        c.number("config.causal_delay", cfg_d["causal_delay"], 0.0, MAX_DELAY_S)
    c.number("config.min_delay", cfg_d["min_delay"], 0.0, MAX_DELAY_S)
    c.number("config.max_lead", cfg_d["max_lead"], 0.0, MAX_WINDOW_S)
    if cfg_d["R"] not in R_RULES:
        c.number("config.R", cfg_d["R"], 0.0, 1e12)
    return cfg_d


def _check_layout(c: _Checker, meta: dict, cfg: ModelConfig, delay: float,
                  window: float) -> tuple[list[str], list[str]]:
    """``muscles``, ``joints``, ``fs`` and the delay and window in samples."""
    muscles = c.names("muscles", c.get(meta, "muscles"), MAX_MUSCLES)
    joints = c.names("joints", c.get(meta, "joints"), MAX_JOINTS)
    fs = c.number("fs", c.get(meta, "fs"), 0.0, MAX_FS, lo_open=True)
    d_s = c.number("delay_samples", c.get(meta, "delay_samples"), 0, 1e6, integer=True)
    if d_s != lag_samples(delay, fs):
        raise c.fail("delay_samples", f"{d_s} does not match config.delay {delay} s at "
                                      f"fs {fs} Hz ({lag_samples(delay, fs)} samples)")
    w_s = c.number("window_samples", c.get(meta, "window_samples"), 1, 1e6, integer=True)
    w_expect = lag_samples(window, fs) if cfg.sequence else 1
    if w_s != w_expect or w_s < 1:
        raise c.fail("window_samples", f"{w_s} does not match config.window {window} s at "
                                       f"fs {fs} Hz ({w_expect} samples)")
    return muscles, joints


def _check_normalisation(c: _Checker, meta: dict, muscles: list[str]) -> None:
    """``normalisation``: a mean and a positive SD per muscle; ``n_features``."""
    norm = c.get(meta, "normalisation")
    for key in ("mean", "std"):
        v = c.get(norm, key, "normalisation.")
        if not isinstance(v, list) or len(v) != len(muscles):
            raise c.fail(f"normalisation.{key}", f"must be a list of {len(muscles)} numbers "
                                                 f"(one per muscle)")
        for i, x in enumerate(v):
            if key == "std":
                c.number(f"normalisation.std[{i}] ({muscles[i]})", x, 0.0, 1e6, lo_open=True)
            else:
                c.number(f"normalisation.mean[{i}] ({muscles[i]})", x, -1e6, 1e6)
    c.number("n_features", c.get(meta, "n_features"), 1, MAX_HIDDEN + MAX_MUSCLES + 1,
             integer=True)


def _check_bounds(c: _Checker, meta: dict, cfg: ModelConfig, joints: list[str]) -> None:
    """``bounds`` (one per joint) and ``threshold``, and that each joint's T_dz is its
    rule's (exactly 2 L_B* under the paper's rule at its level)."""
    bounds = c.get(meta, "bounds")
    if not isinstance(bounds, list) or len(bounds) != len(joints):
        raise c.fail("bounds", f"must be a list of {len(joints)} entries (one per joint)")
    th = c.get(meta, "threshold")
    if not isinstance(th, dict):
        raise c.fail("threshold", "must be an object")
    if th.get("rule") not in THRESHOLDS:
        raise c.fail("threshold.rule", f"{th.get('rule')!r} must be one of "
                                       f"{sorted(THRESHOLDS)}")
    c.number("threshold.level", th.get("level"), 0.0, 1.0, lo_open=True)
    th_t = th.get("t_dz")
    if not isinstance(th_t, list) or len(th_t) != len(joints):
        raise c.fail("threshold.t_dz", f"must be a list of {len(joints)} numbers")
    for j, v in enumerate(th_t):
        c.number(f"threshold.t_dz[{j}]", v, 0.0, 2 * L_B_RANGE[1])
    for j, b in enumerate(bounds):
        p = f"bounds[{j}] ({joints[j]})."
        lb = c.number(p + "l_b_star", c.get(b, "l_b_star", p), *L_B_RANGE)
        c.number(p + "k_star", c.get(b, "k_star", p), 0, cfg.max_steps, integer=True)
        c.number(p + "C", c.get(b, "C", p), 0.0, 1e12)
        c.number(p + "R", c.get(b, "R", p), 0.0, 1e12)
        c.number(p + "delta", c.get(b, "delta", p), 0.0, 1.0, lo_open=True)
        c.number(p + "lr", c.get(b, "lr", p), 0.0, 1e6, lo_open=True)
        c.number(p + "n", c.get(b, "n", p), 1, 1e12, integer=True)
        c.number(p + "train_mae", c.get(b, "train_mae", p), 0.0, 1e6)
        tdz = c.number(p + "t_dz", c.get(b, "t_dz", p), 0.0, 2 * L_B_RANGE[1])
        want, what = float(th_t[j]), f"threshold.t_dz[{j}] ({th['rule']} rule)"
        if th["rule"] == "paper" and abs(float(th["level"]) - P_B_STAR) < 1e-12:
            want, what = 2.0 * lb, "2 L_B* (the paper's rule)"
        if abs(tdz - want) > 1e-9 * max(1.0, want) or abs(float(th_t[j]) - tdz) > 1e-9 * max(
                1.0, tdz):
            raise c.fail(p + "t_dz", f"{tdz} is not {what} = {want}")


def expected_tensors(cfg, n_muscles: int, n_joints: int) -> tuple[dict, int]:
    """Names -> (dtype, shape) of the tensors a checkpoint of ``cfg`` holds, and the number
    of features m, from a network built on torch's ``meta`` device (no memory)."""
    import torch  # lazy: torch, tqdm (importing this module does not load it)

    from emgdz.models.nets import build_net  # lazy: torch, only once the metadata is valid

    with torch.device("meta"):
        net = build_net(cfg, n_muscles, n_joints)
    spec = {f"net.{k}": ("F32", tuple(v.shape)) for k, v in net.state_dict().items()}
    # n_features: the feature module's int (nn.Module.__getattr__ types it Tensor | Module)
    m = int(net.features.n_features)  # type: ignore[arg-type]
    spec["bound.coef"] = ("F64", (m, n_joints))
    spec["input.mean"] = ("F64", (n_muscles,))
    spec["input.std"] = ("F64", (n_muscles,))
    return spec, m


def _nbytes(dtype: str, shape: tuple) -> int:
    n = _DTYPES[dtype]
    for s in shape:
        n *= int(s)
    return n


def _exists(path: Path) -> None:
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint file {path} is missing")


def read_meta(path: Path) -> dict:
    """Read and parse ``model.json`` (size-capped); one-line errors."""
    _exists(path)
    size = path.stat().st_size
    if size == 0:
        raise CheckpointError(path, "(file)", "is empty")
    if size > MAX_JSON_BYTES:
        raise CheckpointError(path, "(file)", f"is {size} bytes; a model.json is at most "
                                              f"{MAX_JSON_BYTES}")
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise CheckpointError(path, "(file)", f"is not UTF-8 text ({exc.reason})") from None
    except json.JSONDecodeError as exc:
        raise CheckpointError(path, "(document)", f"is not valid JSON: {exc.msg} at line "
                                                  f"{exc.lineno} column {exc.colno}") from None
    except RecursionError:
        raise CheckpointError(path, "(document)", "is not valid JSON: nested too deeply"
                              ) from None


def read_weights(path: Path, meta: dict, spec: dict) -> tuple[bytes, dict]:
    """Read ``model.safetensors``: size cap, SHA-256, header (names, dtypes, shapes,
    offsets) and the core copy, all before any tensor is built. Returns (file bytes,
    header)."""
    _exists(path)
    size = path.stat().st_size
    data_bytes = sum(_nbytes(d, s) for d, s in spec.values())
    if size < 8:
        raise CheckpointError(path, "(file)", f"is {size} bytes: empty or truncated")
    if size > data_bytes + 8 + MAX_HEADER_BYTES:
        raise CheckpointError(path, "(file)", f"is {size} bytes; the architecture in "
                                              f"model.json needs {data_bytes} bytes of "
                                              f"tensors")
    raw = path.read_bytes()
    digest = sha256_bytes(raw)
    if digest != meta["weights_sha256"]:
        raise CheckpointError(path, "weights_sha256",
                              f"checksum {digest[:16]}... does not match model.json "
                              f"({meta['weights_sha256'][:16]}...): the file is corrupted or "
                              f"was modified")
    (n_header,) = struct.unpack("<Q", raw[:8])
    if n_header > MAX_HEADER_BYTES or 8 + n_header > len(raw):
        raise CheckpointError(path, "(header)", f"header length {n_header} is invalid for "
                                                f"a file of {len(raw)} bytes (not a "
                                                f"safetensors file, or truncated)")
    try:
        header = json.loads(raw[8:8 + n_header].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        raise CheckpointError(path, "(header)", "is not a safetensors header (not a "
                                                "safetensors file?)") from None
    if not isinstance(header, dict):
        raise CheckpointError(path, "(header)", "is not a safetensors header")
    meta_block = header.pop("__metadata__", None) or {}
    names = set(header)
    extra, missing = sorted(names - set(spec)), sorted(set(spec) - names)
    if extra:
        raise CheckpointError(path, f"tensor {extra[0]}", "is not part of the architecture "
                                                          "in model.json (extra tensor)")
    if missing:
        raise CheckpointError(path, f"tensor {missing[0]}", "is missing")
    body = len(raw) - 8 - n_header
    spans = []
    for name, (dtype, shape) in spec.items():
        ent = header[name]
        if not isinstance(ent, dict):
            raise CheckpointError(path, f"tensor {name}", "has a malformed header entry")
        if ent.get("dtype") != dtype:
            raise CheckpointError(path, f"tensor {name}", f"dtype {ent.get('dtype')!r}, "
                                                          f"expected {dtype!r}")
        if [*shape] != ent.get("shape"):
            raise CheckpointError(path, f"tensor {name}", f"shape {ent.get('shape')}, "
                                                          f"expected {list(shape)}")
        off = ent.get("data_offsets")
        if (not isinstance(off, list) or len(off) != 2
                or not all(isinstance(o, int) for o in off)
                or off[1] - off[0] != _nbytes(dtype, shape) or off[0] < 0 or off[1] > body):
            raise CheckpointError(path, f"tensor {name}", f"byte range {off} is invalid "
                                                          f"(truncated file?)")
        spans.append(tuple(off))
    spans.sort()
    if spans[0][0] != 0 or spans[-1][1] != body or any(
            a[1] != b[0] for a, b in zip(spans, spans[1:], strict=False)):
        raise CheckpointError(path, "(header)", "tensor byte ranges overlap or leave gaps")
    core_txt = meta_block.get(_CORE_KEY) if isinstance(meta_block, dict) else None
    if not isinstance(core_txt, str):
        raise CheckpointError(path, _CORE_KEY, "is missing from the header metadata")
    try:
        core = json.loads(core_txt)
    except (json.JSONDecodeError, RecursionError):
        raise CheckpointError(path, _CORE_KEY, "is not valid JSON") from None
    mine = core_of(meta)
    for key in _CORE_FIELDS:
        if core.get(key) != mine[key]:
            raise CheckpointError(path.with_name("model.json"), key,
                                  f"does not match the copy stored in {path.name} (edited "
                                  f"model.json, or files from different runs)")
    return raw, header


def check_tensors(path: Path, tensors: dict) -> None:
    """Every tensor finite; the input std strictly positive."""
    import torch  # lazy: torch, tqdm (importing this module does not load it)

    for name, t in tensors.items():
        if not bool(torch.isfinite(t).all()):
            n_bad = int((~torch.isfinite(t)).sum())
            raise CheckpointError(path, f"tensor {name}", f"has {n_bad} non-finite value(s)")
    if bool((tensors["input.std"] <= 0).any()):
        raise CheckpointError(path, "tensor input.std", "must be > 0 for every muscle")


def read_checkpoint(folder: str | Path) -> tuple[dict, Any, dict]:
    """Validate and read a checkpoint folder; return (meta, ModelConfig, tensors).

    Parameters
    ----------
    folder : str or Path
        A run folder holding ``model.json`` and ``model.safetensors``.

    Returns
    -------
    meta : dict
        The validated ``model.json``.
    config : ModelConfig
        The model configuration it describes (:func:`validate_meta`).
    tensors : dict of str to torch.Tensor
        The weights, every one finite, of the shapes the architecture expects.

    Raises
    ------
    CheckpointError
        ``folder`` is not a folder; ``model.json`` is invalid; ``n_features``, a tensor's
        name or shape, or the normalisation does not match; the weights file cannot be
        read or has non-finite values or a non-positive ``input.std``.
    """
    # lazy: safetensors (importing this module does not load it)
    from safetensors import SafetensorError

    # lazy: safetensors, torch, tqdm (importing this module does not load it)
    from safetensors.torch import load

    folder = Path(folder)
    if not folder.is_dir():
        raise CheckpointError(folder, "(folder)", "is not a run folder")
    jpath, wpath = folder / "model.json", folder / "model.safetensors"
    meta = read_meta(jpath)
    cfg = validate_meta(meta, jpath)
    spec, m = expected_tensors(cfg, len(meta["muscles"]), len(meta["joints"]))
    if meta["n_features"] != m:
        raise CheckpointError(jpath, "n_features", f"{meta['n_features']} does not match "
                                                   f"the architecture ({m})")
    raw, _ = read_weights(wpath, meta, spec)
    try:
        tensors = load(raw)
    except (SafetensorError, ValueError, RuntimeError) as exc:
        raise CheckpointError(wpath, "(file)", f"cannot be read: {exc}") from None
    check_tensors(wpath, tensors)
    for key in ("mean", "std"):
        if tensors[f"input.{key}"].tolist() != meta["normalisation"][key]:
            raise CheckpointError(jpath, f"normalisation.{key}", "does not match tensor "
                                                                 f"input.{key}")
    return meta, cfg, tensors


__all__ = ["FORMAT", "CheckpointError", "read_checkpoint", "validate_meta"]
