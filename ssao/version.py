"""The installed ssao's version (`ssao --version`, batch manifests)."""
from __future__ import annotations


def ssao_version() -> str:
    from importlib import metadata

    try:
        return metadata.version("ssao")
    except metadata.PackageNotFoundError:  # a source tree that was never installed
        return "unknown"
