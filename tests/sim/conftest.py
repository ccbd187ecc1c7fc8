"""A small model trained on simulated demonstrations through the real extract and train CLIs."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def sim_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Record 2 simulated minutes in the room and the house, extract, train briefly, export."""
    pytest.importorskip("torch")
    from data_tools.cli import main as extract
    from sim.record import record
    from sim.world import get_world
    from training.cli import main as train

    root = tmp_path_factory.mktemp("sim_model")
    bags = []
    for world, seed in (("room", 1), ("house", 2)):
        bag = root / f"{world}.bag"
        record(get_world(world), bag, minutes=1.0, seed=seed)
        bags.append(str(bag))
    assert extract(["bag", *bags, "-o", str(root / "ds"), "--quiet"]) == 0
    model = root / "model"
    assert train([str(root / "ds"), "-o", str(model), "--epochs", "8", "--quiet"]) == 0
    return model
