import inspect
import pathlib
import subprocess
import warnings

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root():
    return ROOT


def cargo_run(*args):
    """Run a cargo target of this workspace and return its stdout."""
    return subprocess.run(["cargo", "run", "-q", *args], cwd=ROOT, check=True, capture_output=True, text=True).stdout


def is_diag(m):
    """A diagnostic message (Vector's DiagRequest / DiagResponse attribute): ISO-TP frames a
    tester and an ECU exchange when asked, never cyclic."""
    attrs = m.dbc.attributes if m.dbc else {}
    return any(attrs.get(a) is not None and attrs[a].value == 1 for a in ("DiagRequest", "DiagResponse"))


def app_messages(db):
    """The messages the nodes' applications send at their cycle times: not the lockstep
    clock's (EhbLockstepOnly), which only a lockstep run carries, nor the diagnostic ones."""
    def lockstep_only(m):
        a = m.dbc.attributes.get("EhbLockstepOnly") if m.dbc else None
        return a is not None and a.value == 1
    return [m for m in db.messages if not lockstep_only(m) and not is_diag(m)]


def checks_of(module_globals, fixture, **others):
    """The checks of a real-time run: every test function of the module that takes `fixture`,
    called with the run's output for it and `others` by name, as one callable (for
    test_vcan.in_guest_retried). Their warnings are kept for the tests themselves, and a
    test that skips is passed over."""
    tests = [f for n, f in module_globals.items()
             if n.startswith("test_") and callable(f) and fixture in inspect.signature(f).parameters]
    assert tests, f"no test takes {fixture}"

    def check(out):
        for f in tests:
            args = {p: out if p == fixture else others[p] for p in inspect.signature(f).parameters}
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    f(**args)
                except pytest.skip.Exception:
                    pass
    return check
