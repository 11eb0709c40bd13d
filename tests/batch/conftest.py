"""Short seeded recordings for the batch tests, and the configuration they are tracked with."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from crowdscan import app
from crowdscan.config import Config

CONFIG_TOML = "[background.reference]\nlearn_time = 2.0\n"
"""Learn the background in 2 s, so that 8 s recordings have tracks."""


@pytest.fixture(scope="session")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    root = tmp_path_factory.mktemp("batch-recs")
    out = []
    for seed in (1, 2, 3):
        app.simulate("corridor", root / f"c{seed}", duration=8.0, seed=seed)
        out.append(root / f"c{seed}" / "recording.mcap")
    return out


@pytest.fixture(scope="session")
def config_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("batch-config") / "config.toml"
    path.write_text(CONFIG_TOML)
    return path


@pytest.fixture(scope="session")
def config(config_file: Path) -> Config:
    return Config.load(config_file)


@pytest.fixture
def free_port() -> int:
    """A TCP port on localhost that nobody listens on (now)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
