"""A ``collide serve`` of one's own: started on a free loopback port with a database in a
temporary folder, stopped (SIGTERM, then SIGKILL) when the ``with`` block ends. For examples,
tests and notebooks; production services are started by their operators."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from typing import Optional, Sequence


def find_binary(binary: Optional[str] = None) -> str:
    """The ``collide`` executable: ``binary``, else ``$COLLIDE_BIN``, else ``collide`` on the
    PATH, else ``target/release/collide`` under the current folder (a source checkout)."""
    for candidate in (binary, os.environ.get("COLLIDE_BIN"), shutil.which("collide"),
                      os.path.join(os.getcwd(), "target", "release", "collide")):
        if candidate and os.path.isfile(candidate) and os.access(candidate, os.X_OK):
            return candidate
    raise FileNotFoundError("no collide binary: build it (cargo build --release) or install it "
                            "(cargo install --path .), or set COLLIDE_BIN")


class LocalServer:
    """``with LocalServer() as url: ...`` runs a service for the block's duration."""

    def __init__(self, binary: Optional[str] = None, workers: int = 1, threads_per_job: int = 1,
                 args: Sequence[str] = ()):
        self.binary = find_binary(binary)
        self.workers = workers
        self.threads_per_job = threads_per_job
        self.args = list(args)
        self.url: Optional[str] = None
        self._dir: Optional[tempfile.TemporaryDirectory] = None
        self._proc: Optional[subprocess.Popen] = None

    def __enter__(self) -> str:
        self._dir = tempfile.TemporaryDirectory(prefix="collide-local-")
        db = os.path.join(self._dir.name, "collide.db")
        cmd = [self.binary, "serve", "--bind", "127.0.0.1:0", "--db", db, "--workers", str(self.workers),
               "--threads-per-job", str(self.threads_per_job), *self.args]
        env = dict(os.environ, COLLIDE_LOG=os.environ.get("COLLIDE_LOG", "warn"))
        self._proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, env=env, text=True)
        line = self._proc.stdout.readline()
        try:
            addr = json.loads(line)["listening"]
        except (ValueError, KeyError):
            self.__exit__(None, None, None)
            raise RuntimeError(f"collide serve did not start: {line!r}") from None
        self.url = f"http://{addr}"
        return self.url

    def __exit__(self, *exc: object) -> None:
        if self._proc is not None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            if self._proc.stdout:
                self._proc.stdout.close()
            self._proc = None
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None
