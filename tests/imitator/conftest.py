import pytest


@pytest.fixture(scope="session")
def config():
    from posetriplet.imitator.task import ImitatorConfig

    return ImitatorConfig()


@pytest.fixture(scope="session")
def refs(demo, humanoid):
    """walk, kick and run retargeted at 30 fps."""
    from posetriplet.humanoid.retarget import reference_from_joints

    return [reference_from_joints(*demo[n], humanoid, 30.0, n) for n in ("walk", "kick", "run")]
