"""W&B with no key at all: ``wandb_credentials`` says so, ``prepare_wandb`` picks offline, and ``encircle train
--wandb`` then logs offline files without a key, a login or a network.

Every test starts from an environment with no ``WANDB_*`` variable, ``HOME`` in a temporary folder and
``NETRC`` at a file that is absent or that the test writes, so the machine's own W&B login cannot leak in.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml

from rllib_encircle.training.tune_run import prepare_wandb, wandb_credentials

ROOT = Path(__file__).resolve().parents[1]
KEY = "0123456789abcdef0123456789abcdef01234567"  # the shape of a W&B key (40 hex digits), not a real one
TINY = {
    "ppo": {"train_batch_size_per_learner": 200, "minibatch_size": 128, "num_epochs": 1},
    "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 2},
    "evaluation": {"interval": 0, "episodes": 1, "final_episodes": 0},
    "curriculum": {"stages": [{"n_robots": 2}]},
    "stop": {"iterations": 2, "env_steps": None, "minutes": None},
    "record": {"enabled": False},
}
"""Two updates of 200 env steps on the algorithm's own runner; no evaluation, final test or recording."""


def _no_wandb_env(home: Path) -> dict[str, str]:
    """This process's environment without any W&B variable, with HOME and NETRC in ``home``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("WANDB_")}
    env.update(HOME=str(home), NETRC=str(home / "netrc"))
    return env


@pytest.fixture
def no_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """No W&B variable, HOME at ``tmp_path`` and NETRC at the absent ``tmp_path/netrc``; returns that path."""
    for name in [k for k in os.environ if k.startswith("WANDB_")]:
        monkeypatch.delenv(name)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("NETRC", str(tmp_path / "netrc"))
    return tmp_path / "netrc"


def _netrc(path: Path, machine: str) -> Path:
    path.write_text(f"machine {machine}\n  login user\n  password {KEY}\n", encoding="utf-8")
    path.chmod(0o600)
    return path


def test_no_key_means_offline(no_key: Path) -> None:
    assert not no_key.exists()
    assert wandb_credentials() is False, "no WANDB_API_KEY and no netrc file: no credentials"
    no_key.write_text("", encoding="utf-8")
    assert wandb_credentials() is False, "an empty netrc file holds no credentials"
    assert prepare_wandb() == "offline"
    assert os.environ["WANDB_MODE"] == "offline", "the mode must reach Ray's workers through the environment"


def test_an_explicit_online_mode_without_a_key_goes_offline(no_key: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WANDB_MODE", "online")
    assert prepare_wandb() == "offline", "online without credentials fails at wandb.init (no key, no tty)"
    assert os.environ["WANDB_MODE"] == "offline"


@pytest.mark.parametrize("mode", ["disabled", "offline"])
def test_the_users_own_mode_is_kept(no_key: Path, monkeypatch: pytest.MonkeyPatch, mode: str) -> None:
    monkeypatch.setenv("WANDB_MODE", mode)
    assert prepare_wandb() == mode
    assert os.environ["WANDB_MODE"] == mode


@pytest.mark.parametrize(
    ("base_url", "machine", "found"),
    [
        (None, "api.wandb.ai", True),
        (None, "wandb.example.com", False),
        ("https://wandb.example.com", "wandb.example.com", True),
        ("https://wandb.example.com", "api.wandb.ai", False),
        # wandb (0.32) writes host:port as the machine of a server with a port; older wandb wrote the host alone
        ("http://wandb.example.com:8080", "wandb.example.com:8080", True),
        ("http://wandb.example.com:8080", "wandb.example.com", True),
        ("http://wandb.example.com:8080", "wandb.example.com:9090", False),
    ],
)
def test_a_netrc_entry_counts_only_for_the_wandb_host(
    no_key: Path, monkeypatch: pytest.MonkeyPatch, base_url: str | None, machine: str, found: bool
) -> None:
    if base_url is not None:
        monkeypatch.setenv("WANDB_BASE_URL", base_url)
    _netrc(no_key, machine)
    assert wandb_credentials() is found, f"netrc machine {machine} with WANDB_BASE_URL={base_url}: expected {found}"
    assert prepare_wandb() == ("online" if found else "offline")
    assert os.environ.get("WANDB_MODE") == (None if found else "offline"), "with credentials the mode is left alone"


def test_the_default_netrc_file_counts_as_wandb_reads_it(no_key: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No NETRC: ``~/.netrc`` (as ``wandb login`` writes it), even readable by others, which wandb accepts
    but Python's ``netrc`` refuses for the default file."""
    monkeypatch.delenv("NETRC")
    home_netrc = no_key.parent / ".netrc"
    assert wandb_credentials() is False, "no ~/.netrc yet"
    _netrc(home_netrc, "api.wandb.ai")
    assert wandb_credentials() is True, "~/.netrc (mode 600) with an api.wandb.ai entry"
    home_netrc.chmod(0o644)
    assert wandb_credentials() is True, "~/.netrc (mode 644): wandb reads it, so it counts"


class _Listener:
    """A TCP port on 127.0.0.1 that counts the connections made to it (a W&B server that must stay unused)."""

    def __init__(self) -> None:
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.connections = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            self.connections += 1
            conn.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()


def test_encircle_train_with_wandb_and_no_key_logs_offline(tmp_path: Path) -> None:
    """The real command line with no key anywhere: it finishes, says it logs offline and writes the offline run.

    WANDB_BASE_URL points at a local port that counts connections: offline W&B must not call its server.
    """
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY), encoding="utf-8")
    out = tmp_path / "runs" / "tiny"
    env = _no_wandb_env(tmp_path)
    server = _Listener()
    env.update(
        WANDB_DIR=str(tmp_path / "wandb_dir"),
        WANDB_CONFIG_DIR=str(tmp_path / "wandb_config"),
        WANDB_CACHE_DIR=str(tmp_path / "wandb_cache"),
        WANDB_BASE_URL=f"http://127.0.0.1:{server.port}",
    )
    argv = [sys.executable, "-m", "rllib_encircle.cli", "train", "--config", str(config), "--out", str(out), "--wandb"]
    try:
        done = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    finally:
        server.close()
    console = done.stdout + done.stderr
    assert done.returncode == 0, f"encircle train --wandb with no key failed:\n{console[-4000:]}"
    assert "logging offline" in done.stderr, f"expected the offline notice on stderr, got:\n{done.stderr[-2000:]}"
    # WANDB_DIR set: wandb writes there (unset, it writes under the trial folder, Ray's logging actor's cwd)
    wandb_dir = Path(env["WANDB_DIR"])
    runs = sorted(p for p in tmp_path.rglob("offline-run-*") if p.is_dir())
    assert runs, f"no offline W&B run folder under {tmp_path}"
    assert [run.parent for run in runs] == [wandb_dir / "wandb"], f"expected one offline run in WANDB_DIR, got {runs}"
    assert list(runs[0].glob("*.wandb")), f"{runs[0]} holds no .wandb log: {sorted(runs[0].iterdir())}"
    results = [line for path in out.rglob("result.json") for line in path.read_text().splitlines() if line.strip()]
    assert len(results) == TINY["stop"]["iterations"], f"expected one result.json line per update, got {results}"
    assert server.connections == 0, f"offline W&B connected {server.connections} times to WANDB_BASE_URL"
    assert not (tmp_path / "netrc").exists() and not (tmp_path / ".netrc").exists(), "nothing logged in"
