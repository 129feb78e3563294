"""``abfcert torcs setup``: install TORCS, fetch the headers, build and install our robot.

Steps (each skipped when already done, so running it again is cheap):

1. apt: Debian's ``torcs``, ``g++`` and ``libplib-dev`` (needs root; skipped when present).
2. headers: the ``torcs`` *source* package of the installed version, fetched through a
   private apt configuration (a ``deb-src`` twin of the machine's own Debian entries, lists
   under the cache dir; /etc/apt is never modified), of which only the ~70 header files the
   robot needs are extracted. apt checks the archive signature and the file checksums.
3. build: ``g++`` compiles ``torcs-robot/abfcert.cpp`` against those headers and Debian's
   TORCS libraries (rebuilt when the sources change).
4. install: a private library dir of symbolic links to the system's modules, libraries and
   drivers, plus our robot.
5. smoke test: one short race in console mode (lock step, exact 20 ms, reset guard).
"""

from __future__ import annotations

import filecmp
import hashlib
import json
import os
import re
import shutil
import subprocess
import tarfile
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from abfcert.torcs.errors import TorcsError, TorcsMissing
from abfcert.torcs.paths import ROBOT, Layout, SystemTorcs, find_system, layout, robot_sources

APT_PACKAGES = ("torcs", "g++", "libplib-dev")

HEADER_DIRS = (
    "src/interfaces",
    "src/libs/tgf",
    "src/libs/robottools",
    "src/linux",
    "src/libs/math",
    "src/modules/simu/simuv2",
)
"""Source-tree directories whose ``*.h`` files the robot includes (SOLID's too, below)."""

Say = Callable[[str], None]


@dataclass(frozen=True)
class AptSource:
    """One ``deb`` entry of the machine's apt configuration."""

    uris: tuple[str, ...]
    suites: tuple[str, ...]
    components: tuple[str, ...]
    signed_by: str | None


def _run(
    cmd: list[str], what: str, *, cwd: Path | None = None, env: dict[str, str] | None = None
) -> str:
    try:
        done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    except FileNotFoundError:
        raise TorcsError(f"{what}: {cmd[0]} not found") from None
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        raise TorcsError(f"{what} failed (exit {done.returncode}): {' | '.join(tail)}")
    return done.stdout


# -- 1. apt packages -----------------------------------------------------------------------


def package_version(name: str, field: str = "Version") -> str | None:
    """The installed version of a Debian package (``field`` may be ``source:Version``)."""
    try:
        out = subprocess.run(
            ["dpkg-query", "-W", "-f", f"${{Status}}\t${{{field}}}", name],
            capture_output=True,
            text=True,
            check=False,
        )
    except FileNotFoundError:
        return None
    status, _, version = out.stdout.partition("\t")
    return version if out.returncode == 0 and status.endswith(" installed") else None


def ensure_packages(say: Say, *, allow_apt: bool = True) -> None:
    missing = [p for p in APT_PACKAGES if package_version(p) is None]
    if not missing:
        say(f"apt packages present: {', '.join(APT_PACKAGES)}")
        return
    if not allow_apt:
        raise TorcsMissing(
            f"missing Debian packages: {' '.join(missing)} (setup ran with --no-apt)"
        )
    if os.geteuid() != 0:
        raise TorcsMissing(
            f"missing Debian packages; run as root: apt-get install {' '.join(missing)}"
        )
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    say("apt-get update")
    _run(["apt-get", "update", "-q"], "apt-get update", env=env)
    say(f"apt-get install {' '.join(missing)} (TORCS and its data are ~400 MB)")
    _run(
        ["apt-get", "install", "-y", "-q", "--no-install-recommends", *missing],
        "apt-get install",
        env=env,
    )


# -- 2. headers from the source package ----------------------------------------------------


def _deb822(text: str) -> Iterator[dict[str, str]]:
    for stanza in re.split(r"\n\s*\n", text):
        fields: dict[str, str] = {}
        key = None
        for line in stanza.splitlines():
            if line.startswith("#") or not line.strip():
                continue
            if line[0].isspace() and key:
                fields[key] += " " + line.strip()
                continue
            key, _, value = line.partition(":")
            key = key.strip().lower()
            fields[key] = value.strip()
        if fields:
            yield fields


def machine_sources(etc: Path = Path("/etc/apt")) -> list[AptSource]:
    """The ``deb`` entries of the machine's apt configuration (deb822 and one-line forms)."""
    found: list[AptSource] = []
    files = [etc / "sources.list", *sorted((etc / "sources.list.d").glob("*"))]
    for f in files:
        if not f.is_file():
            continue
        text = f.read_text(errors="replace")
        if f.suffix == ".sources":
            for st in _deb822(text):
                if "deb" in st.get("types", "").split() and st.get("enabled", "yes") != "no":
                    found.append(
                        AptSource(
                            tuple(st.get("uris", "").split()),
                            tuple(st.get("suites", "").split()),
                            tuple(st.get("components", "").split()),
                            st.get("signed-by"),
                        )
                    )
        elif f.suffix == ".list" or f.name == "sources.list":
            for line in text.splitlines():
                m = re.match(
                    r"^\s*deb\s+(\[(?P<opts>[^]]*)\]\s+)?(?P<uri>\S+)\s+(?P<suite>\S+)"
                    r"\s+(?P<comps>.+)$",
                    line,
                )
                if m:
                    opts = dict(o.split("=", 1) for o in (m["opts"] or "").split() if "=" in o)
                    found.append(
                        AptSource(
                            (m["uri"],),
                            (m["suite"],),
                            tuple(m["comps"].split()),
                            opts.get("signed-by"),
                        )
                    )
    return found


def os_codename(os_release: Path = Path("/etc/os-release")) -> str:
    for line in os_release.read_text().splitlines():
        if line.startswith("VERSION_CODENAME="):
            return line.split("=", 1)[1].strip().strip('"')
    raise TorcsError(f"no VERSION_CODENAME in {os_release}")


def deb_src_entries(sources: list[AptSource], codename: str) -> str:
    """deb822 ``deb-src`` stanzas for the machine's entries of its own suite."""
    stanzas = []
    for src in sources:
        if codename not in src.suites or "main" not in src.components:
            continue
        lines = [
            "Types: deb-src",
            f"URIs: {' '.join(src.uris)}",
            f"Suites: {codename}",
            "Components: main",
        ]
        if src.signed_by:
            lines.append(f"Signed-By: {src.signed_by}")
        stanzas.append("\n".join(lines))
    if not stanzas:
        raise TorcsError(
            f"no apt 'deb' entry for Debian {codename} main found in /etc/apt; add one so the "
            "torcs source package can be fetched"
        )
    return "\n\n".join(stanzas) + "\n"


def _apt_options(apt: Path) -> list[str]:
    return [
        "-o",
        f"Dir::Etc::SourceList={apt / 'empty.list'}",
        "-o",
        f"Dir::Etc::SourceParts={apt / 'sources.list.d'}",
        "-o",
        f"Dir::State::Lists={apt / 'lists'}",
        "-o",
        f"Dir::Cache={apt / 'cache'}",
        "-o",
        "APT::Sandbox::User=root" if os.geteuid() == 0 else "Debug::NoLocking=1",
    ]


def headers_dir(where: Layout, version: str) -> Path:
    return where.headers / version


def _header_member(name: str) -> bool:
    parts = name.split("/", 1)
    if len(parts) != 2 or not name.endswith(".h"):
        return False
    rel = parts[1]
    if rel.startswith("src/modules/simu/simuv2/SOLID-2.0/include/"):
        return True
    return any(rel.rsplit("/", 1)[0] == d for d in HEADER_DIRS)


def _extract_with_tar(tarball: Path, dest: Path) -> None:
    """GNU tar (about twice as fast as :mod:`tarfile` on this xz stream)."""
    # '*' matches '/' here, so the simuv2 pattern also takes SOLID's headers (and more,
    # which extract_headers removes again).
    patterns = [f"*/{d}/*.h" for d in HEADER_DIRS]
    dest.mkdir(parents=True, exist_ok=True)
    _run(
        [
            "tar",
            "-xf",
            str(tarball),
            "-C",
            str(dest),
            "--strip-components=1",
            "--wildcards",
            "--no-same-owner",
            *patterns,
        ],
        "extracting headers",
    )


def _extract_with_tarfile(tarball: Path, dest: Path) -> None:
    with tarfile.open(tarball, "r:*") as tar:
        for member in tar:
            if member.isfile() and _header_member(member.name):
                rel = Path(member.name.split("/", 1)[1])
                if ".." in rel.parts or rel.is_absolute():
                    continue
                target = dest / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                src = tar.extractfile(member)
                assert src is not None
                target.write_bytes(src.read())


def extract_headers(tarball: Path, dest: Path) -> int:
    """Extract the header files the robot needs (and only those); returns their count."""
    if shutil.which("tar"):
        _extract_with_tar(tarball, dest)
    else:
        _extract_with_tarfile(tarball, dest)
    # Anything else a pattern caught (nothing today) is removed: headers only.
    for f in [p for p in dest.rglob("*") if p.is_file()]:
        if not _header_member("x/" + str(f.relative_to(dest))):
            f.unlink()
    (dest / "include").mkdir(exist_ok=True)
    return sum(1 for p in (dest / "src").rglob("*.h"))


def ensure_headers(where: Layout, say: Say) -> Path:
    version = package_version("torcs", "source:Version")
    if version is None:
        raise TorcsMissing("the torcs package is not installed")
    dest = headers_dir(where, version)
    if (dest / "COMPLETE").is_file():
        say(f"headers of torcs {version} present")
        return dest
    apt = where.apt
    (apt / "sources.list.d").mkdir(parents=True, exist_ok=True)
    (apt / "lists" / "partial").mkdir(parents=True, exist_ok=True)
    (apt / "cache" / "archives" / "partial").mkdir(parents=True, exist_ok=True)
    (apt / "empty.list").write_text("")
    (apt / "sources.list.d" / "debian-src.sources").write_text(
        deb_src_entries(machine_sources(), os_codename())
    )
    say("fetching the source index (private apt lists)")
    _run(["apt-get", *_apt_options(apt), "update", "-q"], "apt-get update (deb-src)")
    with tempfile.TemporaryDirectory(dir=where.root) as tmp:
        say(f"downloading the torcs {version} source package (~394 MB)")
        _run(
            ["apt-get", *_apt_options(apt), "source", "--download-only", "-q", f"torcs={version}"],
            "apt-get source",
            cwd=Path(tmp),
        )
        tarballs = sorted(Path(tmp).glob("torcs_*.orig.tar.*"))
        if not tarballs:
            raise TorcsError("apt-get source produced no torcs orig tarball")
        say("extracting the headers the robot needs (~30 s)")
        staging = Path(tmp) / "headers"
        n = extract_headers(tarballs[0], staging)
        if n < 30:
            raise TorcsError(f"only {n} header files found in {tarballs[0].name}")
        (staging / "COMPLETE").write_text(f"{n} headers from {tarballs[0].name}\n")
        if dest.exists():
            shutil.rmtree(dest)
        dest.parent.mkdir(parents=True, exist_ok=True)
        staging.rename(dest)
        # TORCS's own build exposes src/libs/math as <tmath/...>.
        (dest / "include" / "tmath").symlink_to(dest / "src" / "libs" / "math")
    say(f"{n} headers in {dest}")
    return dest


# -- 3. build ------------------------------------------------------------------------------


def source_digest(src: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(src.glob("*.[ch]*")):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def compile_command(src: Path, headers: Path, system: SystemTorcs, out: Path) -> list[str]:
    inc = [headers / d for d in HEADER_DIRS if d != "src/libs/math"]
    inc += [headers / "include", headers / "src/modules/simu/simuv2/SOLID-2.0/include"]
    return [
        "g++",
        "-O2",
        "-fPIC",
        "-shared",
        "-Wall",
        "-o",
        str(out),
        str(src / f"{ROBOT}.cpp"),
        *[f"-I{p}" for p in inc],
        f"-L{system.shared_libs}",
        "-l:librobottools.so",
        "-l:libtgf.so",
        "-ldl",
        f"-Wl,-rpath,{system.shared_libs}",
    ]


def _manifest(where: Layout) -> dict[str, str]:
    try:
        data = json.loads(where.manifest.read_text())
    except (OSError, ValueError):
        return {}
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}


def ensure_robot(where: Layout, headers: Path, system: SystemTorcs, say: Say) -> Path:
    src = robot_sources()
    if src is None:
        raise TorcsMissing("the robot sources (torcs-robot/) are not shipped with this install")
    digest = source_digest(src)
    out = where.build / f"{ROBOT}.so"
    man = _manifest(where)
    if out.is_file() and man.get("source_sha256") == digest and man.get("headers") == str(headers):
        say("robot up to date")
        return out
    where.build.mkdir(parents=True, exist_ok=True)
    say("compiling the robot")
    tmp = out.with_suffix(".so.tmp")
    _run(compile_command(src, headers, system, tmp), "compiling the robot")
    tmp.replace(out)
    where.manifest.write_text(
        json.dumps(
            {
                "source_sha256": digest,
                "headers": str(headers),
                "torcs_version": package_version("torcs") or "?",
            },
            indent=2,
        )
        + "\n"
    )
    return out


# -- 4. private library dir ----------------------------------------------------------------


def _link(target: Path, link: Path) -> None:
    if link.is_symlink() and Path(os.readlink(link)) == target:
        return
    if link.is_symlink() or link.is_file():
        link.unlink()
    elif link.is_dir():
        shutil.rmtree(link)
    link.symlink_to(target)


def install_libdir(where: Layout, robot: Path, system: SystemTorcs, say: Say) -> None:
    lib = where.libdir
    (lib / "drivers").mkdir(parents=True, exist_ok=True)
    _link(system.libdir / "modules", lib / "modules")
    _link(system.libdir / "lib", lib / "lib")
    for d in sorted((system.libdir / "drivers").iterdir()):
        if d.name != ROBOT:
            _link(d, lib / "drivers" / d.name)
    mine = lib / "drivers" / ROBOT
    if mine.is_symlink():
        mine.unlink()
    mine.mkdir(exist_ok=True)
    if where.robot_so.is_file() and filecmp.cmp(robot, where.robot_so, shallow=False):
        say(f"private TORCS directory up to date ({lib})")
        return
    tmp = where.robot_so.with_suffix(".tmp")
    shutil.copyfile(robot, tmp)
    tmp.replace(where.robot_so)
    say(f"installed into {lib}")


# -- 5. smoke test -------------------------------------------------------------------------


def smoke_test(where: Layout, say: Say) -> dict[str, float]:
    from abfcert.torcs import protocol as P
    from abfcert.torcs.bridge import Session

    with Session(where=where) as s:
        first = s.state.copy()
        for _ in range(50):
            last = s.step(0.0, 0.3)
        period = (last[P.S["substeps"]] - first[P.S["substeps"]]) / 50
        result = {"period_substeps": period, "reset_ok": float(s.reset_supported)}
    if period != 10:
        raise TorcsError(f"smoke test: control period was {period} physics steps, not 10")
    reset = "on" if result["reset_ok"] else "OFF"
    say(f"smoke test passed (20 ms lock step; in-process reset {reset})")
    return result


def setup(
    *, allow_apt: bool = True, say: Say = print, where: Layout | None = None, smoke: bool = True
) -> Layout:
    """Run every step; returns the layout of the ready installation."""
    where = where or layout()
    where.root.mkdir(parents=True, exist_ok=True)
    steps = 5 if smoke else 4
    say(f"[1/{steps}] Debian packages")
    ensure_packages(say, allow_apt=allow_apt)
    system = find_system()
    if system is None:
        raise TorcsMissing("torcs is installed but torcs-bin was not found under /usr/lib/*/torcs")
    say(f"[2/{steps}] TORCS headers")
    headers = ensure_headers(where, say)
    say(f"[3/{steps}] robot module")
    robot = ensure_robot(where, headers, system, say)
    say(f"[4/{steps}] private TORCS directory")
    install_libdir(where, robot, system, say)
    if smoke:
        say(f"[5/{steps}] smoke test")
        smoke_test(where, say)
    return where
