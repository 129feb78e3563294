"""One TORCS process driven in lock step: launch, exchange, reset, shut down.

:class:`Session` starts ``torcs-bin`` in console mode (no display) with its own run
directory, UDP port and random token, so several sessions run side by side. Each
:meth:`Session.step` sends one action and returns the state 20 ms of simulated time later.
Both sides time out: the robot exits when no request comes (or when this process is gone),
and every wait here polls the process, so a dead TORCS is a clear :class:`TorcsError`, not a
hang. :meth:`Session.close` (also run by a finalizer at garbage collection and interpreter
exit) ends the race, kills the process if needed and removes the run directory.
"""

from __future__ import annotations

import os
import secrets
import shutil
import socket
import subprocess
import tempfile
import time
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from abfcert.torcs import protocol as P
from abfcert.torcs.errors import TorcsError, TorcsMissing
from abfcert.torcs.paths import Layout, SystemTorcs, find_system, layout
from abfcert.torcs.race import Race, write_run_dir

RUN_PREFIX = "abfcert-torcs-"
"""Every session's run directory starts with this (tests look for leftover processes by it)."""


@dataclass(frozen=True)
class Timeouts:
    """Seconds to wait for the first state, for each answer, and for the robot's own wait."""

    start: float = 60.0
    answer: float = 20.0
    robot: float = 60.0
    settle: float = 1.0


@dataclass(frozen=True)
class Pose:
    """A placement for :meth:`Session.place`: where along the centre line, and the state."""

    dist: float
    d_e: float
    theta_e: float
    v_x: float
    v_y: float = 0.0
    r: float = 0.0


def _kill(proc: subprocess.Popen[bytes], run: Path | None, sock: socket.socket) -> None:
    """Finalizer: stop the process and remove the run directory (idempotent)."""
    try:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(2.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5.0)
    finally:
        sock.close()
        if run is not None:
            shutil.rmtree(run, ignore_errors=True)


class Session:
    """A running TORCS race with our robot, driven step by step."""

    def __init__(
        self,
        race: Race | None = None,
        *,
        timeouts: Timeouts | None = None,
        where: Layout | None = None,
        system: SystemTorcs | None = None,
        keep_run_dir: bool = False,
    ) -> None:
        self.race = race or Race()
        self.timeouts = timeouts or Timeouts()
        self._where = where or layout()
        found = system or find_system()
        if found is None:
            raise TorcsMissing("TORCS is not installed (run `abfcert torcs setup`)")
        self.system = found
        if not self._where.robot_so.is_file():
            raise TorcsMissing(
                f"the abfcert robot is not built in {self._where.root} (run `abfcert torcs setup`)"
            )
        self.race.validate(self.system)
        self._seq = 0
        self._token = secrets.randbits(31)
        self._request = np.zeros(len(P.REQUEST_FIELDS))
        self._closed = False
        self.state: np.ndarray = np.zeros(len(P.STATE_FIELDS))
        self._where.runs.mkdir(parents=True, exist_ok=True)
        self.run_dir = Path(tempfile.mkdtemp(prefix=RUN_PREFIX, dir=self._where.runs))
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._proc: subprocess.Popen[bytes] | None = None
        self._finalizer: weakref.finalize[Any, Any] | None = None
        try:
            self._launch(keep_run_dir)
        except BaseException:
            self._sock.close()
            if self._proc is None:
                shutil.rmtree(self.run_dir, ignore_errors=True)
            self.close()
            raise

    # -- lifecycle ---------------------------------------------------------------------

    def _launch(self, keep_run_dir: bool) -> None:
        race_file = write_run_dir(self.run_dir, self.race, self.system)
        self._sock.bind(("127.0.0.1", 0))
        port = self._sock.getsockname()[1]
        env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
        env.update(
            LD_LIBRARY_PATH=str(self.system.shared_libs),
            ABFCERT_TORCS_PORT=str(port),
            ABFCERT_TORCS_TOKEN=str(self._token),
            ABFCERT_TORCS_TIMEOUT_MS=str(int(self.timeouts.robot * 1000)),
            ABFCERT_TORCS_SETTLE_MS=str(int(self.timeouts.settle * 1000)),
        )
        cmd = [
            str(self.system.binary),
            "-l",
            str(self.run_dir / "local"),
            "-L",
            str(self._where.libdir),
            "-D",
            str(self.system.datadir),
            "-r",
            str(race_file),
        ]
        self._log = open(self.run_dir / "torcs.log", "wb")  # noqa: SIM115
        self._proc = subprocess.Popen(
            cmd,
            cwd=self.system.datadir,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self._log.close()
        self._finalizer = weakref.finalize(
            self, _kill, self._proc, None if keep_run_dir else self.run_dir, self._sock
        )
        self._sock.settimeout(0.25)
        self.state = self._first_state()

    def _first_state(self) -> np.ndarray:
        deadline = time.monotonic() + self.timeouts.start
        while True:
            try:
                data, addr = self._sock.recvfrom(65536)
            except TimeoutError:
                self._check_alive("while starting")
                if time.monotonic() > deadline:
                    raise TorcsError(
                        f"TORCS sent no state within {self.timeouts.start:.0f} s of starting"
                        f"{self._log_tail()}"
                    ) from None
                continue
            msg = P.unpack(data, self._token)
            if msg is not None and addr[0] == "127.0.0.1" and msg[0] == P.Kind.STATE:
                self._sock.connect(addr)
                return msg[2]

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    @property
    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def close(self) -> None:
        """End the race and remove the run directory; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        if self.alive:
            try:
                self._sock.send(
                    P.pack_request(P.Kind.END, self._seq + 1, self._token, self._request)
                )
                assert self._proc is not None
                self._proc.wait(2.0)
            except (OSError, subprocess.TimeoutExpired):
                pass
        if self._finalizer is not None:
            self._finalizer()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- exchanges ---------------------------------------------------------------------

    def _log_tail(self) -> str:
        try:
            text = (self.run_dir / "torcs.log").read_text(errors="replace")
        except OSError:
            return ""
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return f" (last output: {lines[-1][:200]})" if lines else ""

    def _why_ended(self) -> str:
        bits = int(self.state[P.S["car_state"]])
        if bits & P.CAR_STATE_OUT:
            return (
                f" (the car was out of the race: state bits {bits:#x}, damage "
                f"{self.state[P.S['damage']]:g})"
            )
        return self._log_tail()

    def _check_alive(self, when: str) -> None:
        if self._proc is not None and self._proc.poll() is not None:
            code = self._proc.returncode
            if code == 0:
                raise TorcsError(f"the TORCS race ended {when}{self._why_ended()}")
            raise TorcsError(f"TORCS exited with code {code} {when}{self._log_tail()}")

    def _exchange(self, kind: P.Kind) -> np.ndarray:
        if self._closed:
            raise TorcsError("the TORCS session is closed")
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        try:
            self._sock.send(P.pack_request(kind, self._seq, self._token, self._request))
        except OSError as e:
            self._check_alive("before the request")
            raise TorcsError(f"cannot send to the TORCS robot: {e}") from None
        deadline = time.monotonic() + self.timeouts.answer
        while True:
            try:
                data = self._sock.recv(65536)
            except TimeoutError:
                self._check_alive(f"while waiting for the answer to {kind.name}")
                if time.monotonic() > deadline:
                    raise TorcsError(
                        f"no answer from TORCS within {self.timeouts.answer:.0f} s"
                    ) from None
                continue
            except ConnectionRefusedError:
                time.sleep(0.05)
                self._check_alive(f"while waiting for the answer to {kind.name}")
                continue
            msg = P.unpack(data, self._token)
            if msg is not None and msg[0] == P.Kind.BYE:
                raise TorcsError(f"the TORCS race ended{self._why_ended()}")
            if msg is None or msg[1] != self._seq:
                continue  # stale or foreign
            got, _, values = msg
            if got == P.Kind.STATE:
                self.state = values
                return values
            if got == P.Kind.ERROR:
                code = int(values[0])
                raise TorcsError(f"TORCS refused {kind.name}: {P.ERROR_TEXT.get(code, code)}")
            raise TorcsError(f"the TORCS race ended{self._log_tail()}")

    def step(
        self,
        steer: float,
        accel: float,
        brake: float = 0.0,
        *,
        clutch: float = 0.0,
        gear: int = 1,
        auto_gear: bool = True,
    ) -> np.ndarray:
        """Apply commands for one 20 ms control period; returns the state after it."""
        q = self._request
        q[:6] = (steer, accel, brake, clutch, gear, 1.0 if auto_gear else 0.0)
        return self._exchange(P.Kind.ACT)

    def save(self, slot: int) -> np.ndarray:
        """Snapshot the car (slot 0 holds the settled start and is best left alone)."""
        self._slot(slot)
        return self._exchange(P.Kind.SAVE)

    def restore(self, slot: int = 0) -> np.ndarray:
        """Restore a snapshot bit-exactly; slot 0 is the settled start of the race."""
        self._slot(slot)
        return self._exchange(P.Kind.RESTORE)

    def place(self, pose: Pose) -> np.ndarray:
        """Restore the start, then place the car at ``pose`` rolling without slip."""
        q = self._request
        i = P.R["pose_dist"]
        q[i : i + 6] = (pose.dist, pose.d_e, pose.theta_e, pose.v_x, pose.v_y, pose.r)
        return self._exchange(P.Kind.PLACE)

    @property
    def reset_supported(self) -> bool:
        """Whether the robot's struct-layout guard passed (in-process reset works)."""
        return bool(self.state[P.S["reset_ok"]])

    def _slot(self, slot: int) -> None:
        if not 0 <= slot < P.SLOTS:
            raise TorcsError(f"snapshot slot must be in [0, {P.SLOTS})")
        self._request[P.R["slot"]] = slot
