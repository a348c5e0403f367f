"""A content-addressed cache of trained f-MDPs in the artifact store.

The key is the sha256 of everything that determines an f-MDP's policy and its scores: the cache
format, the setting and its imitator's dynamics, the demonstrator, the content of its
demonstration subset, every f-MDP and RL option (budget included) and the training seed. What only
uses the scores (sigma, C, the GAIfO stage) is not in it, so a sweep over sigma trains each f-MDP
once; a demonstration percentage changes the subset, hence the key. The imitator enters by its
name and dynamics parameters; how it is built (entry point, keyword arguments, episode limit) is
pinned per ``CACHE_VERSION`` by a test (tests/harness/test_fmdp_cache.py), so a change there comes
with a new version. The code that trains and scores an f-MDP is not in the key: a change to what
it gives needs a new version too, or the entries it touches removed.

An entry ``<root>/<key>/`` holds ``scores.npz`` (D per demonstration and one example rollout),
``policy.zip`` (the SB3 policy) and ``meta.json`` (the key's inputs, training time). It is written
into a temporary folder and renamed into place, so a reader sees a whole entry or none. Whoever
trains holds ``<root>/locks/<key>.lock`` (a file lock: valid across processes and, on a shared
file system, across nodes), so concurrent trials asking for the same key train it once: the
others wait and read the entry. Every training appends one line to ``<root>/trainings.jsonl``.

The cache heals itself: an entry that cannot be read (a truncated or garbled ``scores.npz``, a
folder without it) is a miss; under the key's lock it is moved aside to
``<root>/broken/<key>-<time>/`` (kept for a post-mortem) and retrained. Files and folders are
fsynced before the rename, and temporary folders that a killed writer left are removed by the
next writer of that key.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from filelock import FileLock

from algos.config import FmdpConfig
from algos.demonstrations import DemonstrationSet
from algos.fmdp import Scores
from algos.trial import ADDED_LATER
from envs import Setting

CACHE_VERSION = 1
SCORE_FIELDS = ("distances", "sim_steps", "example_index", "example_rollout", "example_demo")
NOT_IN_KEY = {"score_batch"}
"""f-MDP options that change how fast scoring runs, not what it gives."""
KEYED_UNLESS_DEFAULT = {
    "windows": 1,
    "unequal_lengths": "sum",
    **{name: value for (section, name), value in ADDED_LATER.items() if section == "fmdp"},
}
"""Options added after entries were written: left out of the key at these values (which give what
those entries hold), so the entries stay valid; the f-MDP fields of ``algos.trial.ADDED_LATER``
among them (the two before it were added while trial keys still held them)."""
SCORING_REVISIONS = {("unequal_lengths", "mass"): 2}
"""Options whose scoring changed after entries were written, and the revision of it: their entries
hash it too, so those written before are never read (``unequal_lengths: mass`` counts the discount
mass from step 1 on since revision 2)."""
KEY_PINNED = {"train_on": "all"}
"""Options whose effect the key already holds (which demonstrations an f-MDP trains on is their
content hash): hashed at this one value whatever they are, so both values share an entry when they
train on the same set and entries written with this value stay valid."""


def key_inputs(
    setting: Setting, demonstrator: str, demos: DemonstrationSet, config: FmdpConfig, seed: int
) -> dict[str, Any]:
    """Everything the key hashes, as JSON-able data (also stored in the entry's meta.json)."""
    fmdp = {
        k: KEY_PINNED.get(k, v)
        for k, v in config.model_dump(mode="json").items()
        if k not in NOT_IN_KEY and not (k in KEYED_UNLESS_DEFAULT and v == KEYED_UNLESS_DEFAULT[k])
    }
    if config.conditioning != "time":  # what t/T measures changes nothing then
        fmdp.pop("time_along", None)
    revisions = {f"{k}_revision": r for (k, v), r in SCORING_REVISIONS.items() if fmdp.get(k) == v}
    fmdp.update(revisions)
    return {
        "cache_version": CACHE_VERSION,
        "setting": setting.name,
        "imitator": {"gym_id": setting.imitator.gym_id, "params": dict(setting.imitator.params)},
        "demonstrator": demonstrator,
        "demonstrations": {"n": len(demos), "sha256": demos.content_hash()},
        "fmdp": fmdp,
        "seed": int(seed),
    }


def _fsync(path: Path) -> None:
    """Flush a file's or a folder's content to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fmdp_key(inputs: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


class FmdpCache:
    """See the module docstring. ``root`` must be shared by every process that uses the cache."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def entry(self, key: str) -> Path:
        return self.root / key

    def get(self, key: str) -> Scores | None:
        """The cached scores of ``key``, or None (also where the entry cannot be read)."""
        path = self.entry(key) / "scores.npz"
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                if any(f not in z.files for f in SCORE_FIELDS):
                    return None
                return Scores(
                    distances=np.asarray(z["distances"], dtype=np.float64),
                    sim_steps=int(z["sim_steps"]),
                    example_index=int(z["example_index"]),
                    example_rollout=z["example_rollout"],
                    example_demo=z["example_demo"],
                )
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
            return None

    def get_or_train(
        self, key: str, inputs: dict[str, Any], train: Callable[[], tuple[Scores, Any]]
    ) -> tuple[Scores, bool]:
        """The entry of ``key``, trained by ``train`` (returning scores and an SB3 model) if absent.

        Returns (scores, True if this call trained them).
        """
        found = self.get(key)
        if found is not None:
            return found, False
        (self.root / "locks").mkdir(parents=True, exist_ok=True)
        with FileLock(str(self.root / "locks" / f"{key}.lock")):
            found = self.get(key)  # someone else may have trained it while we waited
            if found is not None:
                return found, False
            self._set_aside(key)
            self._clear_temporaries(key)
            t0 = time.time()
            scores, model = train()
            seconds = time.time() - t0
            self._write(key, inputs, scores, model, seconds)
            with open(self.root / "trainings.jsonl", "a") as f:
                f.write(
                    json.dumps({"key": key, "seconds": seconds, "host": socket.gethostname(), "pid": os.getpid()})
                    + "\n"
                )
            return scores, True

    def _set_aside(self, key: str) -> None:
        """An entry folder that ``get`` could not read, moved under broken/ (the key's lock held)."""
        entry = self.entry(key)
        if entry.exists():
            (self.root / "broken").mkdir(exist_ok=True)
            entry.rename(self.root / "broken" / f"{key}-{time.time_ns()}")

    def _clear_temporaries(self, key: str) -> None:
        """Temporary folders of earlier writers of ``key`` (the key's lock held: none is alive)."""
        for tmp in self.root.glob(f".tmp-{key[:12]}-*"):
            shutil.rmtree(tmp, ignore_errors=True)

    def _write(self, key: str, inputs: dict[str, Any], scores: Scores, model: Any, seconds: float) -> None:
        tmp = Path(tempfile.mkdtemp(dir=self.root, prefix=f".tmp-{key[:12]}-"))
        try:
            np.savez(
                tmp / "scores.npz",
                distances=scores.distances,
                sim_steps=np.array(scores.sim_steps),
                example_index=np.array(scores.example_index),
                example_rollout=scores.example_rollout,
                example_demo=scores.example_demo,
            )
            if model is not None:
                model.save(tmp / "policy.zip")
            meta = {"key": key, "inputs": inputs, "train_seconds": seconds, "created": time.time()}
            (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
            for f in tmp.iterdir():
                _fsync(f)
            _fsync(tmp)
            os.replace(tmp, self.entry(key))
            _fsync(self.root)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)

    def trainings(self) -> list[dict[str, Any]]:
        """Every training this cache has recorded, oldest first."""
        path = self.root / "trainings.jsonl"
        if not path.exists():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
