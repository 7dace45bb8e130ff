"""The package's metadata: every console command resolves to a function, and the hashed lock
pins each direct dependency at the version pyproject.toml names (a pin changed in one file
only would install something other than what the package declares)."""

from __future__ import annotations

import importlib
import re
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def project() -> dict:
    return tomllib.loads((HERE / "pyproject.toml").read_text())["project"]


def test_every_console_command_is_a_function_of_the_package() -> None:
    scripts = project()["scripts"]
    assert "pmsgp-train" in scripts and len(scripts) >= 7
    for name, target in scripts.items():
        module, _, func = target.partition(":")
        assert module.startswith("pmsgp_train."), name
        assert callable(getattr(importlib.import_module(module), func)), name


def test_the_lock_pins_every_direct_dependency_at_its_declared_version_with_hashes() -> None:
    lock = (HERE / "requirements.lock").read_text()
    pins = {
        m.group(1).lower().replace("_", "-"): m.group(2)
        for m in re.finditer(r"^([A-Za-z0-9_.-]+)==(\S+)", lock, re.M)
    }
    declared = project()["dependencies"] + project()["optional-dependencies"]["test"]
    for requirement in declared:
        name, _, version = requirement.partition("==")
        assert version, f"{requirement}: not pinned exactly"
        assert pins.get(name.lower()) == version, f"{name}: pyproject {version}, lock {pins.get(name.lower())}"
    # Every locked package carries at least one hash (pip's hash-checking mode needs them all).
    blocks = re.split(r"^(?=[A-Za-z0-9_.-]+==)", lock, flags=re.M)
    for block in filter(str.strip, blocks):
        if not block.startswith("#"):
            assert "--hash=sha256:" in block, block.splitlines()[0]
