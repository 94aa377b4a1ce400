"""Content-keyed cache of stage results (architecture "Scenes: compute only what is
required").

**Key.** A stage's result is stored under

    sha256(JSON{stage, params, inputs: {input stage: its key}, package version,
                code: sha256 of the source files of the modules that compute it,
                results_schema: the results-file layout version})

so a change of a parameter, of an upstream result, of the package version or of the
code (one byte of any listed module) gives another key: the old entry is simply not
found. Modules that do not exist (yet) enter the code hash as "absent", so their
arrival also misses the cache.

**Entries.** ``ROOT/entries/<key>/`` holds ``meta.json`` (stage, key, scene, params,
inputs, version, code hash, creation time, and the size and SHA-256 of every payload
file) and the payload: ``result.h5`` (the stage's result tree, see :func:`write_tree`)
and any files the stage produced (figures, a potentials file). An entry is written in a
temporary directory and renamed into place when complete (a crash leaves no half entry).
On lookup every file is checked against its recorded size and SHA-256: an entry that is
unreadable or fails the check is reported as invalid, removed and recomputed, never
trusted.

**Location.** ``$RBCSHEAR_CACHE`` if set, else ``.rbcshear-cache/`` in the working
directory. Resumable sweep files live in ``ROOT/sweeps/``.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.util
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline import __version__
from pipeline.results import SCHEMA_VERSION, read_tree, write_tree

ENV_VAR = "RBCSHEAR_CACHE"
DEFAULT_DIR = ".rbcshear-cache"
RESULT_FILE = "result.h5"
META_FILE = "meta.json"


# --- canonical JSON and hashing -------------------------------------------------------
def _plain(value):
    """JSON-ready copy: numpy scalars/arrays to Python, tuples to lists, keys to str."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def canonical_json(value) -> str:
    """Deterministic JSON (sorted keys, repr floats; NaN allowed) for hashing."""
    return json.dumps(_plain(value), sort_keys=True, separators=(",", ":"), allow_nan=True)


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path) -> str:
    """Hex SHA-256 of the file at ``path``, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


_SOURCE_CACHE: dict[tuple, str] = {}


def _module_files(name: str) -> list[Path]:
    """Source files of a module ("pkg.mod") or of a whole package ("pkg.*")."""
    whole = name.endswith(".*")
    base = name[:-2] if whole else name
    try:
        spec = importlib.util.find_spec(base)
    except (ImportError, ValueError):
        spec = None
    if spec is None or spec.origin is None or spec.origin in ("built-in", "frozen"):
        return []
    origin = Path(spec.origin)
    if whole and spec.submodule_search_locations:
        return sorted(p for loc in spec.submodule_search_locations for p in Path(loc).rglob("*.py"))
    return [origin]


def module_source_hash(name: str) -> str:
    """SHA-256 of the source of one module (or package ``pkg.*``); "absent" if missing."""
    files = _module_files(name)
    if not files:
        return f"absent:{name}"
    h = hashlib.sha256()
    for path in files:
        st = path.stat()
        tag = (str(path), st.st_mtime_ns, st.st_size)
        digest = _SOURCE_CACHE.get(tag)
        if digest is None:
            digest = sha256_bytes(path.read_bytes())
            _SOURCE_CACHE[tag] = digest
        h.update(path.name.encode() + b"\0" + digest.encode())
    return h.hexdigest()


def code_hash(modules) -> str:
    """Hash of the source code of ``modules`` (names; ``pkg.*`` for a whole package)."""
    h = hashlib.sha256()
    for name in sorted(set(modules)):
        h.update(name.encode() + b"=" + module_source_hash(name).encode() + b"\n")
    return h.hexdigest()


def stage_key(stage: str, params: dict, inputs: dict, code: str, version: str | None = None) -> str:
    """The cache key of a stage (see the module docstring)."""
    if version is None:
        version = __version__
    # the results layout's version too: an entry in an older layout is simply not found
    return sha256_bytes(canonical_json({"stage": stage, "params": params, "inputs": inputs,
                                        "version": version, "code": code,
                                        "results_schema": SCHEMA_VERSION}).encode())


# --- result trees in HDF5: pipeline.results (re-exported here for the cache's users)


# --- one run at a time per key ------------------------------------------------------
class KeyLock:
    """An exclusive lock on one cache key between processes (POSIX ``flock`` on
    ``ROOT/locks/<key>.lock``), held while a run computes that key's stage and writes its
    sweep file or entry. The holder writes who it is (pid, host, stage, scene, start time)
    into the lock file, so a run that has to wait can say which run holds the key. The
    kernel drops the lock when its holder exits or is killed: a crashed run never leaves a
    stale lock behind.

    ``acquire(wait=True, on_wait=callback, timeout=None)``: with wait, block until the
    lock is free, calling ``on_wait(holder)`` once (holder: the dict the holder wrote, or
    {} if unreadable) before blocking; timeout (s) raises :class:`KeyBusy` after that long.
    With wait=False a held key raises :class:`KeyBusy` at once."""

    def __init__(self, path: Path, info: dict):
        self.path = Path(path)
        self.info = dict(info)
        self._fh = None

    def holder(self) -> dict:
        try:
            return json.loads(self.path.read_text() or "{}")
        except (OSError, ValueError):
            return {}

    def acquire(self, wait: bool = True, on_wait=None, timeout: float | None = None) -> "KeyLock":
        import fcntl
        import socket
        import time

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = self.holder()
            if not wait:
                fh.close()
                raise KeyBusy(self.path, holder) from None
            if on_wait is not None:
                on_wait(holder)
            t0 = time.monotonic()
            while True:
                try:
                    fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if timeout is not None and time.monotonic() - t0 > timeout:
                        fh.close()
                        raise KeyBusy(self.path, holder) from None
                    time.sleep(0.05)
        info = dict(self.info, pid=os.getpid(), host=socket.gethostname(),
                    since_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
        fh.seek(0)
        fh.truncate()
        fh.write(json.dumps(info))
        fh.flush()
        self._fh = fh
        return self

    def release(self) -> None:
        if self._fh is not None:
            import fcntl

            self._fh.seek(0)
            self._fh.truncate()
            self._fh.flush()
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None

    def __enter__(self):
        return self if self._fh is not None else self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False


class KeyBusy(RuntimeError):
    """Another run holds a cache key (the message says which run and since when)."""

    def __init__(self, path, holder: dict):
        self.holder = holder
        super().__init__(f"{path}: another run holds this cache key: {describe_holder(holder)}")


def describe_holder(holder: dict) -> str:
    """One line naming the run that holds a key (from the lock file's record)."""
    if not holder:
        return "a run that has not said who it is"
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, computing stage "
            f"{holder.get('stage', '?')!s} of scene {holder.get('scene', '?')!s} since {holder.get('since_utc', '?')}")


# --- the cache ------------------------------------------------------------------------
def default_root() -> Path:
    """The cache directory: ``$RBCSHEAR_CACHE`` if set, else ``.rbcshear-cache/`` in the
    working directory."""
    env = os.environ.get(ENV_VAR)
    return Path(env) if env else Path.cwd() / DEFAULT_DIR


@dataclass
class Entry:
    """A stored cache entry: its ``key``, its directory ``path`` and ``meta`` (the parsed
    meta.json: stage, scene, parameters, inputs, version, creation time, files)."""
    key: str
    path: Path
    meta: dict

    def file(self, name: str) -> Path:
        return self.path / name

    def tree(self) -> dict:
        return read_tree(self.path / RESULT_FILE)

    @property
    def created(self) -> str:
        return self.meta.get("created_utc", "")


class Cache:
    """The stage cache at ``root`` (default :func:`default_root`)."""

    def __init__(self, root=None):
        self.root = Path(root) if root is not None else default_root()

    @property
    def entries_dir(self) -> Path:
        return self.root / "entries"

    @property
    def sweeps_dir(self) -> Path:
        return self.root / "sweeps"

    def entry_path(self, key: str) -> Path:
        return self.entries_dir / key

    def sweep_path(self, key: str) -> Path:
        return self.sweeps_dir / f"{key}.h5"

    def lock(self, key: str, **info) -> KeyLock:
        """The inter-process lock of one key (:class:`KeyLock`; ``info`` is what the holder
        says of itself: stage, scene)."""
        return KeyLock(self.root / "locks" / f"{key}.lock", info)

    # -- validation
    def check(self, key: str) -> tuple[str, str]:
        """("hit", "") for a valid entry, ("miss", "") when absent, ("invalid", why)."""
        path = self.entry_path(key)
        if not path.exists():
            return "miss", ""
        try:
            meta = json.loads((path / META_FILE).read_text())
        except (OSError, ValueError) as exc:
            return "invalid", f"unreadable {META_FILE} ({type(exc).__name__})"
        if meta.get("key") != key:
            return "invalid", "its recorded key does not match"
        for name, info in meta.get("files", {}).items():
            f = path / name
            if not f.is_file():
                return "invalid", f"{name} is missing"
            if f.stat().st_size != info.get("size"):
                return "invalid", f"{name} has the wrong size (truncated or modified)"
            if sha256_file(f) != info.get("sha256"):
                return "invalid", f"{name} fails its checksum"
        return "hit", ""

    def lookup(self, key: str) -> Entry | None:
        """A valid entry, or None; an invalid entry is removed (it will be recomputed)."""
        state, _ = self.check(key)
        if state == "invalid":
            self.remove(key)
            return None
        if state == "miss":
            return None
        meta = json.loads((self.entry_path(key) / META_FILE).read_text())
        return Entry(key, self.entry_path(key), meta)

    def remove(self, key: str) -> None:
        path = self.entry_path(key)
        if path.exists():
            trash = self.root / "tmp" / f"trash-{key}-{os.getpid()}-{id(path)}"
            trash.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.rename(path, trash)
            except OSError:
                trash = path
            shutil.rmtree(trash, ignore_errors=True)

    # -- storing
    def store(self, key: str, meta: dict, tree: dict | None = None,
              files: dict | None = None) -> Entry:
        """Store an entry atomically: ``tree`` as result.h5, ``files`` {name: source path}
        copied in; meta.json (with sizes and checksums) written last, then one rename."""
        (self.root / "tmp").mkdir(parents=True, exist_ok=True)
        self.entries_dir.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f"{key[:12]}.", dir=self.root / "tmp"))
        try:
            if tree is not None:
                write_tree(tmp / RESULT_FILE, tree)
            for name, source in (files or {}).items():
                if "/" in name or name in (META_FILE, RESULT_FILE):
                    raise ValueError(f"cache payload name {name!r} is not allowed")
                shutil.copyfile(source, tmp / name)
            recorded = {}
            for f in sorted(tmp.iterdir()):
                recorded[f.name] = {"size": f.stat().st_size, "sha256": sha256_file(f)}
            full = dict(meta)
            full.update(key=key, files=recorded,
                        created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
            (tmp / META_FILE).write_text(json.dumps(_plain(full), indent=1, allow_nan=True))
            final = self.entry_path(key)
            if final.exists():
                self.remove(key)
            os.rename(tmp, final)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return Entry(key, final, json.loads((final / META_FILE).read_text()))

    # -- listing and cleaning
    def entries(self) -> list[dict]:
        """Every entry: key, stage, scene, size (bytes), created, valid (and why not)."""
        out = []
        if self.entries_dir.is_dir():
            for path in sorted(self.entries_dir.iterdir()):
                if not path.is_dir():
                    continue
                state, why = self.check(path.name)
                try:
                    meta = json.loads((path / META_FILE).read_text())
                except (OSError, ValueError):
                    meta = {}
                size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
                out.append({"key": path.name, "stage": meta.get("stage", "?"),
                            "scene": meta.get("scene", "?"), "size": size,
                            "created": meta.get("created_utc", ""),
                            "valid": state == "hit", "problem": why or None})
        if self.sweeps_dir.is_dir():
            for path in sorted(self.sweeps_dir.glob("*.h5")):
                out.append({"key": path.stem, "stage": "sweep (partial, resumable)",
                            "scene": "?", "size": path.stat().st_size,
                            "created": _dt.datetime.fromtimestamp(
                                path.stat().st_mtime, _dt.timezone.utc).isoformat(timespec="seconds"),
                            "valid": True, "problem": None})
        out.sort(key=lambda e: e["created"])
        return out

    def clean(self, stage: str | None = None) -> dict:
        """Remove every entry (or only those of ``stage``) and partial sweeps (when no stage
        is given). Returns {removed, bytes}."""
        removed, nbytes = 0, 0
        for e in self.entries():
            if e["stage"].startswith("sweep (partial"):
                if stage is not None:
                    continue
                p = self.sweep_path(e["key"])
                nbytes += e["size"]
                p.unlink(missing_ok=True)
                removed += 1
                continue
            if stage is not None and e["stage"] != stage:
                continue
            nbytes += e["size"]
            self.remove(e["key"])
            removed += 1
        if stage is None:
            shutil.rmtree(self.root / "tmp", ignore_errors=True)
        return {"removed": removed, "bytes": nbytes, "root": str(self.root)}


def human_size(n: int) -> str:
    """``n`` bytes as text (``512 B``, ``1.5 kB``, …, up to GB)."""
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024.0
    return f"{n} B"


__all__ = ["Cache", "Entry", "KeyLock", "KeyBusy", "describe_holder", "code_hash",
           "module_source_hash", "stage_key", "canonical_json", "write_tree", "read_tree",
           "sha256_file", "default_root", "human_size", "ENV_VAR"]
