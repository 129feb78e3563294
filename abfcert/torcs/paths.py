"""Where things are: Debian's TORCS, our cache directory, the robot's sources.

Nothing here writes outside the cache directory, ``$ABFCERT_TORCS_HOME`` or, by default,
``$XDG_CACHE_HOME/abfcert/torcs`` (``~/.cache/abfcert/torcs``). The private TORCS library
directory there mirrors the system one with symbolic links and adds our robot, so no system
file is ever touched.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

ROBOT = "abfcert"
"""Module, folder and entry-point name of the robot (TORCS requires them to be equal)."""

DATADIR = Path("/usr/share/games/torcs")


@dataclass(frozen=True)
class SystemTorcs:
    """Debian's TORCS installation (package ``torcs``)."""

    libdir: Path
    datadir: Path = DATADIR

    @property
    def binary(self) -> Path:
        return self.libdir / "torcs-bin"

    @property
    def shared_libs(self) -> Path:
        return self.libdir / "lib"


def find_system() -> SystemTorcs | None:
    """The system TORCS (``/usr/lib/<multiarch>/torcs``), or None when absent."""
    for candidate in sorted(Path("/usr/lib").glob("*/torcs/torcs-bin")):
        if candidate.is_file() and DATADIR.is_dir():
            return SystemTorcs(libdir=candidate.parent)
    return None


def home() -> Path:
    """The cache directory for headers, the built robot and the private library dir."""
    explicit = os.environ.get("ABFCERT_TORCS_HOME")
    if explicit:
        return Path(explicit)
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "abfcert" / "torcs"


@dataclass(frozen=True)
class Layout:
    """The cache directory's structure."""

    root: Path

    @property
    def headers(self) -> Path:
        return self.root / "headers"

    @property
    def apt(self) -> Path:
        return self.root / "apt"

    @property
    def build(self) -> Path:
        return self.root / "build"

    @property
    def libdir(self) -> Path:
        """The private ``-L`` directory handed to ``torcs-bin``."""
        return self.root / "libdir"

    @property
    def robot_so(self) -> Path:
        return self.libdir / "drivers" / ROBOT / f"{ROBOT}.so"

    @property
    def manifest(self) -> Path:
        return self.root / "manifest.json"

    @property
    def runs(self) -> Path:
        """Per-session run directories (removed when a session closes)."""
        return self.root / "runs"


def layout() -> Layout:
    return Layout(home())


def robot_sources() -> Path | None:
    """The robot's C++ sources: shipped in the wheel, or the repository's ``torcs-robot/``."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / "_shipped" / "torcs-robot", here.parents[1] / "torcs-robot"):
        if (candidate / f"{ROBOT}.cpp").is_file() and (candidate / "protocol.h").is_file():
            return candidate
    return None
