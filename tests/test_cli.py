"""The vdlab command: user add, demo (idempotent), headless runs with CSV output, bad values."""

from __future__ import annotations

import csv
import io
import json
from typing import Literal

import numpy as np
import pytest
from fastapi.testclient import TestClient

import labs
from backend.cli import main
from backend.config import Settings
from backend.db.session import init_database
from backend.db.tables import Assignment, Course, Membership, User
from backend.security import verify_password
from labs.base import Dataset, Experiment, ExperimentInputs, Lab, Metric, ParameterSet, Result, Series, param


# -- a small lab of our own, so these tests need no real lab -----------------------------------


class ToyParams(ParameterSet):
    mass: float = param(100.0, unit="kg", description="mass", gt=0, le=1000, gen=(50, 150, 10))
    damped: bool = param(False, unit="-", description="with damping")


class ToyInputs(ExperimentInputs):
    force: float = param(10.0, unit="N", description="step force", ge=0, le=100)
    gains: list[float] = param([1.0], unit="-", description="gains to sweep")
    mode: Literal["fast", "slow"] = param("fast", unit="-", description="speed")


def _run(p: ToyParams, i: ToyInputs, progress) -> Result:
    t = np.linspace(0, 1, 11)
    datasets = [Dataset("time", Series("time", "s", t), [Series("v", "m/s", g * i.force / p.mass * t, "speed")],
                        label=f"gain={g:g}") for g in i.gains]
    return Result(metrics={"accel": Metric(i.force / p.mass, "m/s^2", "acceleration"),
                           "damped": Metric(p.damped, "-", "damping on"),
                           "mode": Metric(i.mode, "-", "mode")},
                  datasets=datasets)


TOY = Lab(id="toy", title="Toy lab", summary="for CLI tests", version="1", parameters=ToyParams,
          experiments=[Experiment("push", "Push", "push it", ToyInputs, _run)], tasks=[])


@pytest.fixture
def toy_lab(monkeypatch):
    monkeypatch.setattr(labs, "registry", lambda: {"toy": TOY})
    return TOY


@pytest.fixture
def db_url(database_url, monkeypatch):
    monkeypatch.setenv("VDLAB_SECRET_KEY", "cli-test-secret")
    return database_url


# -- user add ---------------------------------------------------------------------------------


def test_user_add_generated_and_given_password(db_url, capsys, monkeypatch):
    assert main(["user", "add", "Ada", "--role", "teacher", "--database", db_url, "--email", "ada@example.org"]) == 0
    out = capsys.readouterr().out
    password = out.split("password: ", 1)[1].split()[0]
    monkeypatch.setattr("sys.stdin", io.StringIO("typed-secret-1\n"))
    assert main(["user", "add", "bert", "--role", "student", "--password-stdin", "--database", db_url]) == 0
    assert "password:" not in capsys.readouterr().out
    with init_database(db_url)() as db:
        ada = db.query(User).filter_by(username="ada").one()
        assert ada.role == "teacher" and ada.email == "ada@example.org" and verify_password(password, ada.password_hash)
        assert verify_password("typed-secret-1", db.query(User).filter_by(username="bert").one().password_hash)
    # A taken name fails (1); a bad name or a short password is bad input (2).
    assert main(["user", "add", "ada", "--role", "student", "--database", db_url]) == 1
    assert "taken" in capsys.readouterr().err
    assert main(["user", "add", "no spaces", "--role", "student", "--database", db_url]) == 2
    assert main(["user", "add", "carl", "--role", "student", "--password", "short", "--database", db_url]) == 2
    assert "8 characters" in capsys.readouterr().err


def test_user_add_password_can_sign_in(db_url, capsys):
    assert main(["user", "add", "root", "--role", "admin", "--database", db_url]) == 0
    password = capsys.readouterr().out.split("password: ", 1)[1].split()[0]
    from backend.app import create_app

    client = TestClient(create_app(Settings(database_url=db_url, workers=1)))
    r = client.post("/api/v1/auth/token", data={"username": "root", "password": password})
    assert r.status_code == 200 and r.json()["user"]["role"] == "admin"
    assert main(["user", "set-password", "root", "--password", "another-pass-1", "--database", db_url]) == 0
    assert client.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {r.json()['access_token']}"}).status_code == 401
    assert client.post("/api/v1/auth/token", data={"username": "root", "password": "another-pass-1"}).status_code == 200


# -- demo -------------------------------------------------------------------------------------


def _demo_passwords(out: str) -> dict[str, str]:
    rows = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] in ("teacher", "student"):
            rows[parts[1]] = parts[2]
    return rows


def test_demo_is_idempotent(db_url, capsys, toy_lab):
    assert main(["demo", "--database", db_url]) == 0
    first = capsys.readouterr().out
    assert main(["demo", "--database", db_url]) == 0
    second = capsys.readouterr().out
    pw1, pw2 = _demo_passwords(first), _demo_passwords(second)
    assert set(pw1) == {"teacher", "student1", "student2", "student3"}
    assert pw1 == pw2 and all("-" in p for p in pw1.values())
    with init_database(db_url)() as db:
        course = db.query(Course).filter_by(code="VD101").one()
        roles = {m.user.username: m.role for m in db.query(Membership).filter_by(course_id=course.id)}
        assert roles == {"teacher": "teacher", "student1": "student", "student2": "student", "student3": "student"}
        assert [a.lab_id for a in db.query(Assignment).filter_by(course_id=course.id)] == ["toy"]
        assert db.query(User).count() == 4
        for username, password in pw1.items():
            assert verify_password(password, db.query(User).filter_by(username=username).one().password_hash)


def test_demo_hides_passwords_it_did_not_set(db_url, capsys, toy_lab):
    assert main(["user", "add", "student2", "--role", "student", "--password", "my-own-password", "--database", db_url]) == 0
    capsys.readouterr()
    assert main(["demo", "--database", db_url]) == 0
    out = capsys.readouterr().out
    line = next(l for l in out.splitlines() if l.split()[1:2] == ["student2"])
    assert "not set by the demo" in line
    with init_database(db_url)() as db:
        assert verify_password("my-own-password", db.query(User).filter_by(username="student2").one().password_hash)


def test_demo_has_one_assignment_of_every_registered_lab(db_url, capsys):
    assert main(["demo", "--database", db_url]) == 0
    with init_database(db_url)() as db:
        assert sorted(a.lab_id for a in db.query(Assignment)) == sorted(labs.registry())


# -- run --------------------------------------------------------------------------------------


def test_run_prints_metrics_and_writes_csv(toy_lab, tmp_path, capsys):
    out_csv = tmp_path / "push.csv"
    code = main(["run", "toy", "push", "-p", "mass=50", "-p", "damped=true", "-i", "force=20", "-i", "mode=slow",
                 "--csv", str(out_csv)])
    assert code == 0
    out = capsys.readouterr().out
    accel = next(l for l in out.splitlines() if l.startswith("accel"))
    assert accel.split()[:3] == ["accel", "0.4", "m/s^2"]
    assert next(l for l in out.splitlines() if l.startswith("damped")).split()[1] == "true"
    rows = list(csv.reader(out_csv.read_text().splitlines()))
    assert rows[0] == ["time [s]", "v [m/s]"] and len(rows) == 12
    assert float(rows[-1][1]) == pytest.approx(0.4)


def test_run_lists_and_several_datasets(toy_lab, tmp_path, capsys):
    code = main(["run", "toy", "push", "-i", "gains=1,2.5", "--csv", str(tmp_path / "sweep.csv"), "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["inputs"]["gains"] == [1.0, 2.5] and doc["metrics"]["accel"]["unit"] == "m/s^2"
    files = sorted(p.name for p in tmp_path.glob("sweep-*.csv"))
    assert files == ["sweep-time-gain_1.csv", "sweep-time-gain_2.5.csv"]
    rows = list(csv.reader((tmp_path / "sweep-time-gain_2.5.csv").read_text().splitlines()))
    assert rows[0] == ["time [s]", "v [m/s]"] and float(rows[-1][1]) == pytest.approx(2.5 * 10 / 100)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["-p", "mass=5000"], "parameters.mass = '5000': Input should be less than or equal to 1000 (unit kg)"),
        (["-p", "mass=heavy"], "parameters.mass"),
        (["-p", "mass=nan"], "parameters.mass"),
        (["-i", "mode=medium"], "inputs.mode"),
        (["-i", "gains=a,b"], "inputs.gains.0"),
        (["-p", "colour=red"], "parameters.colour = 'red': unknown name; valid: mass, damped"),
        (["-p", "mass"], "write name=value"),
    ],
)
def test_run_bad_values_exit_2(toy_lab, capsys, argv, expected):
    assert main(["run", "toy", "push", *argv]) == 2
    assert expected in capsys.readouterr().err


def test_run_unknown_lab_or_experiment(toy_lab, capsys):
    assert main(["run", "nolab", "push"]) == 2
    assert "valid: toy" in capsys.readouterr().err
    assert main(["run", "toy", "pull"]) == 2
    assert "valid: push" in capsys.readouterr().err


def test_run_clutch_start_headless(tmp_path, capsys):
    if "clutch-start" not in labs.registry():
        pytest.skip("lab clutch-start is not registered yet")
    out_csv = tmp_path / "f.csv"
    code = main(["run", "clutch-start", "vehicle-start", "-p", "clutch_torque=180", "-i", "with_backlash=true",
                 "--csv", str(out_csv)])
    assert code == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "metric" in out and "value" in out
    paths = [out_csv] if out_csv.exists() else sorted(tmp_path.glob("f-*.csv"))
    assert paths
    rows = list(csv.DictReader(paths[0].read_text().splitlines()))
    assert rows and all(k.endswith("]") for k in rows[0])
    assert all(float(v) == float(v) for v in rows[-1].values() if v)
    # A value out of range names the field.
    assert main(["run", "clutch-start", "vehicle-start", "-p", "clutch_torque=-5"]) == 2
    assert "parameters.clutch_torque" in capsys.readouterr().err


# -- serve ------------------------------------------------------------------------------------


def test_serve_applies_migrations_and_passes_flags(empty_database_url, monkeypatch):
    import uvicorn
    from sqlalchemy import inspect

    from backend.db.session import engine_for

    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(app=app, **kw))
    monkeypatch.setenv("VDLAB_SECRET_KEY", "cli-test-secret")
    url = empty_database_url
    assert main(["serve", "--host", "0.0.0.0", "--port", "8123", "--database", url, "--workers", "3"]) == 0
    assert seen["host"] == "0.0.0.0" and seen["port"] == 8123
    settings = seen["app"].state.settings
    assert settings.database_url == url and settings.workers == 3
    assert "users" in inspect(engine_for(url)).get_table_names()


def test_every_database_command_takes_a_plain_postgresql_url(postgres_server, tmp_path):
    """``VDLAB_DATABASE_URL=postgresql://...`` (no driver named) in real `vdlab` processes: an empty database
    is migrated by the first command, and each command's work is seen by the next."""
    import os
    import subprocess
    import sys

    from backend.db.session import dispose_engines

    url = postgres_server.create_database()  # empty: no template
    plain = url.replace("postgresql+psycopg://", "postgresql://")
    env = {k: v for k, v in os.environ.items() if not k.startswith("VDLAB_")}
    env.update(VDLAB_DATABASE_URL=plain, VDLAB_SECRET_KEY="cli-test-secret")
    vdlab = [sys.executable, "-c", "import sys; from backend.cli import main; sys.exit(main())"]

    def run(*args: str) -> str:
        done = subprocess.run([*vdlab, *args], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, (args, done.stdout, done.stderr)
        return done.stdout

    try:
        assert "VD101" in run("demo")
        run("user", "add", "pgadmin", "--role", "admin", "--password", "pg-secret-123")
        run("user", "set-password", "pgadmin", "--password", "pg-secret-456")
        run("lti", "add-platform", "--issuer", "https://lms.example.org", "--client-id", "vd", "--deployment-id", "d1",
            "--auth-login-url", "https://lms.example.org/auth", "--auth-token-url", "https://lms.example.org/token",
            "--jwks-url", "https://lms.example.org/jwks")
        assert "https://lms.example.org" in run("lti", "list-platforms")
        with init_database(url)() as db:
            admin = db.query(User).filter_by(username="pgadmin").one()
            assert verify_password("pg-secret-456", admin.password_hash)
            assert db.query(User).count() > 1  # the demo's accounts too
    finally:
        dispose_engines(url)
        postgres_server.drop_database(url.rsplit("/", 1)[1])
