"""Shared fixtures.  The suite runs from any folder: files come from the package
(``wdr_control.settings.shipped_file``), and compiled code goes to a temporary compile cache
for the session (warm within the run).  ``WDR_CONTROL_TEST_CACHE=DIR`` keeps one between
runs (a developer's shortcut; CI starts cold)."""

import os

import pytest

from wdr_control.settings import load_model_file, load_study, shipped_file


@pytest.fixture(scope="session", autouse=True)
def compile_cache(tmp_path_factory):
    """Point the compile cache at a session folder (never the user's real cache)."""
    keep = os.environ.get("WDR_CONTROL_TEST_CACHE")
    path = keep or str(tmp_path_factory.mktemp("compile-cache"))
    old = os.environ.get("WDR_CONTROL_CACHE")
    os.environ["WDR_CONTROL_CACHE"] = path
    yield path
    if old is None:
        os.environ.pop("WDR_CONTROL_CACHE", None)
    else:
        os.environ["WDR_CONTROL_CACHE"] = old


@pytest.fixture(scope="session")
def compiled_artifacts(compile_cache):
    """The default study's NMPC (every RK4 step count it may use) and its EKF, built -- and on
    a cold cache compiled -- once for the session, before the first test that needs them."""
    from wdr_control.simulation import make_controller

    study = shipped_study("default")
    spec = next(s for s in study.controllers if s.type == "nmpc")
    return make_controller(spec, study)


@pytest.fixture(autouse=True)
def _compiled_first(request):
    """A test marked ``compile`` gets the session's compiled artefacts before it starts."""
    if request.node.get_closest_marker("compile") is not None:
        request.getfixturevalue("compiled_artifacts")


#: a small study for file and CLI tests (regular waves, a 20-deg set point, no controllers);
#: ``.format(name=..., duration=...)``
SMALL_STUDY = """
name = "{name}"
duration_s = {duration}
dt_s = 0.05
[waves]
height_m = 0.2
length_m = 8.0
[setpoint]
heading_deg = 20.0
"""
#: the shipped paper PID as a [[controllers]] entry
PID_PAPER_ENTRY = '[[controllers]]\nname = "pid-paper"\nconfig = "pid_paper"\n'


def study_file(name: str):
    """Path of a shipped study."""
    return shipped_file("studies", name)


def controller_file(name: str):
    """Path of a shipped controller file."""
    return shipped_file("controllers", name)


def shipped_study(name: str):
    return load_study(study_file(name))


def shipped_model(name: str = "ocean_rambler"):
    return load_model_file(shipped_file("models", name))
