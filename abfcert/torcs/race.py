"""A TORCS race description and the per-session directory it runs in.

Every session gets its own directory: a local dir (``-l``: the race-engine configuration,
our robot's XML, and where TORCS writes race results) and the race XML. Closing the session
removes the whole directory, so no result files are left behind.

The grid is the paper's reset: the car starts at rest on the centre line, ``distance to
start`` metres before the start line (some tracks' own grids override it; the state's
``dist_from_start`` always says where the car really is).
"""

from __future__ import annotations

import re
import shutil
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from xml.sax.saxutils import quoteattr

from abfcert.errors import InputError
from abfcert.torcs.paths import ROBOT, SystemTorcs

_TRACK = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
CATEGORIES = ("road", "oval", "dirt")


@dataclass(frozen=True)
class Race:
    """What to race: the track, the car, and the start position on the grid."""

    track: str = "g-track-1"
    category: str = "road"
    car: str = "car1-trb1"
    distance_to_start: float = 100.0
    laps: int = 10_000
    damage_factor: float = 1.0

    def validate(self, system: SystemTorcs) -> None:
        """Refuse names that are not plain identifiers or do not exist in the data dir."""
        if self.category not in CATEGORIES:
            raise InputError(f"category must be one of {', '.join(CATEGORIES)}", field="category")
        if not _TRACK.match(self.track):
            raise InputError("not a TORCS track name", field="track")
        if not (system.datadir / "tracks" / self.category / self.track).is_dir():
            raise InputError(
                f"no {self.category} track {self.track!r} in {system.datadir / 'tracks'}",
                field="track",
            )
        if not _TRACK.match(self.car) or not (system.datadir / "cars" / self.car).is_dir():
            raise InputError(f"no car {self.car!r} in {system.datadir / 'cars'}", field="car")
        if not 0.0 <= self.distance_to_start < 1e5:
            raise InputError("must be in [0, 1e5) m", field="distance_to_start")
        if not 1 <= self.laps <= 1_000_000:
            raise InputError("must be in [1, 1e6]", field="laps")
        if not 0.0 <= self.damage_factor <= 5.0:
            raise InputError("must be in [0, 5]", field="damage_factor")


def _attr(kind: str, name: str, value: object) -> str:
    return f"<{kind} name={quoteattr(name)} val={quoteattr(str(value))}/>"


def race_xml(race: Race) -> str:
    """The race-manager file: one race of ``laps`` laps, our robot alone, fuel never used."""
    s, n = partial(_attr, "attstr"), partial(_attr, "attnum")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<params name="abfcert" type="param" mode="mw">
  <section name="Header">{s("name", "abfcert")}{s("description", "abfcert session")}
    {n("priority", 10)}</section>
  <section name="Tracks">{n("maximum number", 1)}
    <section name="1">{s("name", race.track)}{s("category", race.category)}</section>
  </section>
  <section name="Races"><section name="1">{s("name", "Race")}</section></section>
  <section name="Race">
    {n("laps", race.laps)}{s("type", "race")}{s("starting order", "drivers list")}
    {s("restart", "no")}{n("fuel consumption factor", 0.0)}{n("damage factor", race.damage_factor)}
    <section name="Starting Grid">
      {n("rows", 1)}{n("distance to start", race.distance_to_start)}
      {n("distance between columns", 20)}{n("offset within a column", 0)}
      {n("initial speed", 0)}{n("initial height", 0.2)}
    </section>
  </section>
  <section name="Drivers">{n("maximum number", 1)}{s("focused module", ROBOT)}{n("focused idx", 0)}
    <section name="1">{n("idx", 0)}{s("module", ROBOT)}</section>
  </section>
</params>
"""


def robot_xml(race: Race) -> str:
    """Our robot's driver file: one driver, index 0, in ``race.car``."""
    s, n = partial(_attr, "attstr"), partial(_attr, "attnum")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<params name={quoteattr(ROBOT)} type="robotdef">
  <section name="Robots"><section name="index"><section name="0">
    {s("name", ROBOT)}{s("desc", "abfcert lock-step bridge")}{s("team", "abfcert")}
    {s("author", "abfcert")}{s("car name", race.car)}{n("race number", 1)}
    {n("red", 1.0)}{n("green", 1.0)}{n("blue", 1.0)}
  </section></section></section>
</params>
"""


def write_run_dir(run: Path, race: Race, system: SystemTorcs) -> Path:
    """Create the session directory; returns the race XML's path."""
    local = run / "local"
    (local / "config").mkdir(parents=True, exist_ok=True)
    (local / "drivers" / ROBOT).mkdir(parents=True, exist_ok=True)
    engine = "config/raceengine.xml"
    shutil.copyfile(system.datadir / engine, local / engine)
    (local / "drivers" / ROBOT / f"{ROBOT}.xml").write_text(robot_xml(race))
    path = run / "race.xml"
    path.write_text(race_xml(race))
    return path


def grid_starts(length: float, n: int) -> tuple[float, ...]:
    """``n`` grid positions evenly spread over a lap of ``length`` m (distance to start)."""
    return tuple(float(round(5.0 + k * (length - 10.0) / n, 1)) for k in range(n))
