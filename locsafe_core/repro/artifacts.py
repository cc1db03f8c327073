"""Stored training results: one directory per (experiment, config hash).

Layout of an artifact directory::

    state.pt          weights and other tensors (torch.save, loaded weights_only)
    metrics.json      the numbers the training produced
    provenance.json   see locsafe_core.repro.provenance
    manifest.json     format version, config hash, SHA-256 of every file

The manifest is written last and the directory is moved into place atomically,
so a directory without a valid manifest is by construction not an artifact.
Loading verifies every checksum and the config hash before anything is used.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from . import atomic

FORMAT = 1
FILES = ("state.pt", "metrics.json", "provenance.json")


class ArtifactError(RuntimeError):
    """An artifact that cannot be used: missing, corrupt or for another config."""


class CorruptArtifactError(ArtifactError):
    """Files missing, unreadable, or not matching their checksums."""


class StaleArtifactError(ArtifactError):
    """A valid artifact trained for a different config than the one asked for."""


@dataclass
class Artifact:
    """The in-memory form of a stored training result."""

    state: dict[str, Any]
    metrics: dict[str, Any]
    provenance: dict[str, Any] = field(default_factory=dict)

    def save(self, dest: Path, config_hash: str) -> Path:
        """Write atomically to directory ``dest`` (replacing any old one)."""
        buffer = io.BytesIO()
        torch.save(self.state, buffer)
        with atomic.atomic_directory(dest) as tmp:
            (tmp / "state.pt").write_bytes(buffer.getvalue())
            atomic.write_json(tmp / "metrics.json", self.metrics)
            atomic.write_json(tmp / "provenance.json", self.provenance)
            manifest = {
                "format": FORMAT,
                "config_hash": config_hash,
                "files": {name: atomic.sha256_file(tmp / name) for name in FILES},
            }
            atomic.write_json(tmp / "manifest.json", manifest)
        return Path(dest)

    @classmethod
    def load(cls, path: Path, expected_hash: str | None = None) -> "Artifact":
        """Load and verify; raises :class:`ArtifactError` subclasses, never half-loads."""
        path = Path(path)
        manifest_path = path / "manifest.json"
        if not manifest_path.is_file():
            raise CorruptArtifactError(f"{path}: no manifest.json (incomplete or not an artifact)")
        try:
            manifest = json.loads(manifest_path.read_text())
            files = manifest["files"]
            stored_hash = manifest["config_hash"]
            fmt = manifest["format"]
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            raise CorruptArtifactError(f"{manifest_path}: unreadable manifest ({err})") from None
        if fmt != FORMAT:
            raise CorruptArtifactError(f"{path}: artifact format {fmt!r}, this code reads {FORMAT}")
        for name in FILES:
            file = path / name
            if not file.is_file():
                raise CorruptArtifactError(f"{path}: missing {name}")
            if atomic.sha256_file(file) != files.get(name):
                raise CorruptArtifactError(f"{file}: checksum does not match the manifest")
        if expected_hash is not None and stored_hash != expected_hash:
            raise StaleArtifactError(
                f"{path}: trained for config {stored_hash[:12]}, asked for {expected_hash[:12]}"
            )
        try:
            state = torch.load(path / "state.pt", map_location="cpu", weights_only=True)
            metrics = json.loads((path / "metrics.json").read_text())
            provenance = json.loads((path / "provenance.json").read_text())
        except Exception as err:  # checksums matched, so this is a format problem
            raise CorruptArtifactError(f"{path}: cannot be read ({err})") from None
        return cls(state=state, metrics=metrics, provenance=provenance)
