"""Setup's pure parts: apt sources, deb-src entries, header selection, race files."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from abfcert.errors import InputError
from abfcert.torcs.errors import TorcsError
from abfcert.torcs.paths import SystemTorcs
from abfcert.torcs.race import Race, grid_starts, race_xml, robot_xml
from abfcert.torcs.setup import (
    _header_member,
    compile_command,
    deb_src_entries,
    machine_sources,
    os_codename,
)


def test_machine_sources_reads_both_formats(tmp_path: Path) -> None:
    (tmp_path / "sources.list.d").mkdir()
    (tmp_path / "sources.list").write_text(
        "# comment\n"
        "deb [signed-by=/k.gpg arch=amd64] http://m.example/debian bookworm main contrib\n"
        "deb-src http://m.example/debian bookworm main\n"
    )
    (tmp_path / "sources.list.d" / "debian.sources").write_text(
        "Types: deb\nURIs: http://deb.example/debian\nSuites: bookworm bookworm-updates\n"
        "Components: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n\n"
        "Types: deb\nURIs: http://other.example\nSuites: nodistro\nComponents: main\n"
        "Enabled: no\n"
    )
    found = machine_sources(tmp_path)
    assert [s.uris for s in found] == [("http://m.example/debian",), ("http://deb.example/debian",)]
    assert found[0].signed_by == "/k.gpg"
    text = deb_src_entries(found, "bookworm")
    assert text.count("Types: deb-src") == 2
    assert "Suites: bookworm\n" in text and "bookworm-updates" not in text
    assert "Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg" in text


def test_no_matching_suite_is_a_clear_error() -> None:
    with pytest.raises(TorcsError, match="no apt 'deb' entry"):
        deb_src_entries([], "bookworm")


def test_os_codename(tmp_path: Path) -> None:
    (tmp_path / "os-release").write_text('NAME="Debian"\nVERSION_CODENAME=bookworm\n')
    assert os_codename(tmp_path / "os-release") == "bookworm"


@pytest.mark.parametrize(
    ("name", "wanted"),
    [
        ("torcs-1.3.7/src/interfaces/car.h", True),
        ("torcs-1.3.7/src/libs/tgf/tgf.h", True),
        ("torcs-1.3.7/src/modules/simu/simuv2/carstruct.h", True),
        ("torcs-1.3.7/src/modules/simu/simuv2/SOLID-2.0/include/3D/Point.h", True),
        ("torcs-1.3.7/src/modules/simu/simuv2/SOLID-2.0/src/Box.h", False),
        ("torcs-1.3.7/src/modules/simu/simuv2/simu.cpp", False),
        ("torcs-1.3.7/src/drivers/bt/driver.h", False),
        ("torcs-1.3.7/data/tracks/road/g-track-1/g-track-1.xml", False),
    ],
)
def test_only_the_needed_headers_are_taken(name: str, wanted: bool) -> None:
    assert _header_member(name) is wanted


def test_compile_command_links_torcs_libraries(tmp_path: Path) -> None:
    cmd = compile_command(
        tmp_path / "src", tmp_path / "h", SystemTorcs(tmp_path / "lib"), tmp_path / "out.so"
    )
    assert cmd[0] == "g++" and "-shared" in cmd and "-fPIC" in cmd
    assert "-l:librobottools.so" in cmd and "-l:libtgf.so" in cmd
    assert f"-I{tmp_path / 'h' / 'include'}" in cmd


def fake_system(tmp_path: Path) -> SystemTorcs:
    data = tmp_path / "data"
    (data / "tracks" / "road" / "g-track-1").mkdir(parents=True)
    (data / "cars" / "car1-trb1").mkdir(parents=True)
    return SystemTorcs(libdir=tmp_path / "lib", datadir=data)


def test_race_validation(tmp_path: Path) -> None:
    system = fake_system(tmp_path)
    Race().validate(system)
    for bad in (
        Race(track="../etc"),
        Race(track="nope"),
        Race(car="x y"),
        Race(category="moon"),
        Race(distance_to_start=-1.0),
        Race(laps=0),
    ):
        with pytest.raises(InputError):
            bad.validate(system)


def test_race_files_escape_and_carry_the_settings() -> None:
    race = Race(track="g-track-1", distance_to_start=123.5, laps=7)
    text = race_xml(race)
    assert 'name="distance to start" val="123.5"' in text
    assert 'name="laps" val="7"' in text
    assert 'name="fuel consumption factor" val="0.0"' in text
    assert '"car1-trb1"' in robot_xml(race)


def test_grid_starts_cover_the_lap() -> None:
    starts = grid_starts(2000.0, 8)
    assert len(starts) == 8 and starts[0] == 5.0 and max(starts) < 2000.0
    assert all(b > a for a, b in itertools.pairwise(starts))
