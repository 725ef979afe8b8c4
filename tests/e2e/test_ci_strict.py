"""Under CI a missing browser fails the run; a user without one gets a skip with the reason.

No browser is started here: these tests run `make browser` with a PATH that holds no chromium
(and no apt-get, so nothing is installed) and call the fixture's decision directly.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from tests.e2e import conftest as e2e

ROOT = Path(__file__).resolve().parents[2]


def _make_browser(tmp_path, ci: str | None) -> subprocess.CompletedProcess:
    make = shutil.which("make")
    if not make:
        pytest.skip("make is not installed")
    env = {"PATH": str(tmp_path)}  # no chromium, no apt-get on this PATH
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([make, "-s", "-C", str(ROOT), "browser"], env=env, capture_output=True, text=True,
                          timeout=60)


@pytest.mark.parametrize("ci", ["true", "1"])
def test_make_browser_fails_under_ci_without_chromium(tmp_path, ci):
    res = _make_browser(tmp_path, ci)
    assert res.returncode != 0, res.stdout + res.stderr
    assert "skipped" not in res.stdout


@pytest.mark.parametrize("ci", [None, "false"])
def test_make_browser_tells_a_user_the_browser_tests_are_skipped(tmp_path, ci):
    res = _make_browser(tmp_path, ci)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "skipped" in res.stdout


def test_missing_browser_fails_the_tests_under_ci(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="may not be skipped"):
        e2e.browser_unavailable("Chromium is not installed")


def test_missing_browser_skips_the_tests_for_a_user(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception):
        e2e.browser_unavailable("Chromium is not installed")


def test_ci_script_is_strict():
    assert 'CI="${CI:-true}"' in (ROOT / ".ci" / "run").read_text()
