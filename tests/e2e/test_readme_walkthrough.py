"""The README's REST walkthrough, run as it stands (bash and curl) against a live server seeded with
the demo course ``make run`` seeds: only the two things the README tells the reader to change are
changed (the server's address and the password ``make run`` printed). So it cannot drift from the
API again: it finds the clutch lab's assignment by its lab, not by assuming its id."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e
README = Path(__file__).resolve().parents[2] / "README.md"


def walkthrough() -> str:
    section = README.read_text(encoding="utf-8").split("## The REST API", 1)[1]
    return re.search(r"```sh\n(.*?)```", section, re.S).group(1)


def answers(text: str) -> list:
    """The JSON answers curl printed one after the other (without newlines between them)."""
    decoder, out, i = json.JSONDecoder(), [], 0
    while i < len(text):
        if text[i].isspace():
            i += 1
            continue
        value, i = decoder.raw_decode(text, i)
        out.append(value)
    return out


def test_the_readme_rest_walkthrough_runs_against_the_demo_course(live_server, tmp_path):
    from backend.demo import demo_password, seed_demo

    if not shutil.which("curl"):
        pytest.skip("curl is not installed")
    secret = live_server.app.state.settings.secret_key
    with live_server.app.state.sessionmaker() as db:
        seed_demo(db, secret)
        db.commit()
    script = walkthrough()
    assert "assignments/1" not in script  # found by lab, never assumed
    script = script.replace("http://127.0.0.1:8000", live_server.url).replace("PASSWORD", demo_password(secret, "student1"))
    out = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr + out.stdout
    courses, me, submission = answers(out.stdout)
    assert any(c["code"] == "VD101" for c in courses)
    assert me["assignment"]["lab"] == "clutch-start"
    header = (tmp_path / "start.csv").read_text(encoding="utf-8").splitlines()[0]
    assert header.startswith("time [s],omega_1") and "omega_2" in header
    assert submission["attempt"] == 1 and set(submission["results"]) >= {"vehicle_inertia", "lockup_speed"}, submission
