"""The ``vdlab`` command: serve, worker, demo, user add / set-password, run, lti (backend/lti/cli.py).

Every command that uses a database applies its pending migrations first
(:func:`backend.db.session.init_database`), so nobody runs a separate migration step.
``--database URL`` overrides ``VDLAB_DATABASE_URL``; other settings come from ``VDLAB_*``.

Exit codes: 0 done, 1 failed (e.g. a taken username, a run that crashed), 2 bad command-line
input (unknown lab, experiment or parameter, a value out of range) with the reason printed.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import types
import typing
from pathlib import Path
from typing import Any, Sequence

from pydantic import BaseModel, ValidationError

from backend.config import Settings
from backend.redact import mask_logging, mask_secrets, mask_url


def _settings(args: argparse.Namespace, **extra: Any) -> Settings:
    overrides = {k: v for k, v in extra.items() if v is not None}
    if getattr(args, "database", None):
        overrides["database_url"] = args.database
    return Settings(**overrides)


def _fail(message: str, code: int = 1) -> int:
    print(f"error: {message}", file=sys.stderr)
    return code


# --------------------------------------------------------------------------------------------
# serve
# --------------------------------------------------------------------------------------------

MAX_HEADER_BYTES = 64 * 1024  # a browser's cookies and a bearer token need a few KB


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.app import create_app
    from backend.http_protocol import guarded_protocol

    settings = _settings(args, workers=args.workers)
    app = create_app(settings)  # applies pending migrations
    app.state.freeze_gc_after_start = True  # one long-lived app in this process (see backend.app)
    queue = f"queue {mask_url(settings.queue_url)}" if settings.queue_url else f"{settings.workers} simulation workers"
    print(f"vdlab: serving http://{args.host}:{args.port} (database {mask_url(settings.database_url)}, {queue})",
          flush=True)
    # h11, not httptools: httptools has no limit on the request head, so a 10 MB header was read
    # into memory and answered 200 (the body limit does not cover headers). h11 refuses a head
    # larger than --max-header-bytes with 400 and closes the connection. The protocol adds a time limit
    # on the head and a cap on one address's connections (backend/http_protocol.py; the body's time limit
    # is the app's). Behind a reverse proxy every connection is the proxy's: no per-address cap there.
    protocol = guarded_protocol(settings.http_header_timeout_s,
                                0 if args.proxy_headers else settings.max_connections_per_client)
    uvicorn.run(app, host=args.host, port=args.port, proxy_headers=args.proxy_headers,
                forwarded_allow_ips=args.forwarded_allow_ips, http=protocol,
                h11_max_incomplete_event_size=args.max_header_bytes, log_config=masked_log_config(),
                timeout_keep_alive=settings.http_keep_alive_s,  # idle keep-alive connections closed after
                limit_concurrency=settings.max_connections)  # more open connections (or requests): 503
    return 0


def masked_log_config() -> dict:
    """uvicorn's logging configuration with every handler's records masked (backend.redact)."""
    import copy

    from uvicorn.config import LOGGING_CONFIG

    config = copy.deepcopy(LOGGING_CONFIG)
    config.setdefault("filters", {})["mask"] = {"()": "backend.redact.MaskingFilter"}
    for handler in config["handlers"].values():
        handler["filters"] = [*handler.get("filters", []), "mask"]
    return config


# --------------------------------------------------------------------------------------------
# worker
# --------------------------------------------------------------------------------------------


def cmd_worker(args: argparse.Namespace) -> int:
    """Executes the queued runs of every web process using this queue (backend/executors/queue_worker.py)."""
    from backend.executors.queue_worker import run_worker

    if args.workers < 1:
        return _fail("-n must be at least 1", 2)
    settings = _settings(args, queue_url=args.queue_url)
    return run_worker(settings, workers=args.workers, burst=args.burst)


# --------------------------------------------------------------------------------------------
# demo
# --------------------------------------------------------------------------------------------


def cmd_demo(args: argparse.Namespace) -> int:
    from backend.config import server_secret
    from backend.db.session import init_database
    from backend.demo import seed_demo

    settings = _settings(args)
    sessionmaker = init_database(settings.database_url)
    secret = server_secret(settings, sessionmaker)
    with sessionmaker() as db:
        report = seed_demo(db, secret)
        db.commit()
        c = report.course
        state = "created" if report.course_created else "already there"
        print(f"Demo course {c.code} \"{c.title}\" (id {c.id}, {state}); database {mask_url(settings.database_url)}")
        print()
        width = max(len(a.username) for a in report.accounts)
        print(f"  {'role':<8} {'username':<{width}}  password")
        for a in report.accounts:
            shown = a.password or "(not set by the demo: unchanged)"
            print(f"  {a.role:<8} {a.username:<{width}}  {shown}")
        print()
        if report.assignments:
            print("  assignments:")
            for row, created in report.assignments:
                print(f"    {row.id:>3}  {row.lab_id:<20} {row.title}{'' if created else '  (already there)'}")
        else:
            print("  no labs are registered yet, so no assignments")
        print()
        print("Sign in at http://127.0.0.1:8000 (vdlab serve). Add an admin with: vdlab user add NAME --role admin")
    return 0


# --------------------------------------------------------------------------------------------
# user
# --------------------------------------------------------------------------------------------


def _password_from(args: argparse.Namespace) -> str | None:
    if args.password_stdin:
        line = sys.stdin.readline()
        return line.rstrip("\r\n")
    return args.password


def cmd_user_add(args: argparse.Namespace) -> int:
    from backend import accounts
    from backend.db.session import init_database
    from backend.errors import ApiError

    password = _password_from(args)
    settings = _settings(args)
    sessionmaker = init_database(settings.database_url)
    with sessionmaker() as db:
        try:
            user, generated = accounts.create_user(db, args.name, args.role, name=args.full_name or "",
                                                   email=args.email or "", password=password)
        except ApiError as exc:
            return _fail(str(exc.detail), 2 if exc.status_code == 422 else 1)
        db.commit()
        print(f"created {user.role} {user.username} (id {user.id})")
        if generated:
            print(f"password: {generated}")
            print("(a one-time password: it is shown only now)")
    return 0


def cmd_user_set_password(args: argparse.Namespace) -> int:
    from sqlalchemy import update

    from backend import accounts
    from backend.db.session import init_database
    from backend.db.tables import Token, utcnow
    from backend.errors import ApiError
    from backend.security import new_password

    password = _password_from(args)
    settings = _settings(args)
    sessionmaker = init_database(settings.database_url)
    with sessionmaker() as db:
        user = accounts.find_user(db, args.name)
        if user is None:
            return _fail(f"no user {args.name!r}")
        generated = None
        if password is None:
            password = generated = new_password()
        try:
            accounts.set_password(db, user, password)
        except ApiError as exc:
            return _fail(str(exc.detail), 2)
        user.must_change_password = generated is not None
        db.execute(update(Token).where(Token.user_id == user.id, Token.revoked_at.is_(None)).values(revoked_at=utcnow()))
        db.commit()
        print(f"new password set for {user.username}; their logins were signed out")
        if generated:
            print(f"password: {generated}")
    return 0


# --------------------------------------------------------------------------------------------
# run
# --------------------------------------------------------------------------------------------

_SEQUENCE_ORIGINS = (list, tuple, set, frozenset, typing.Sequence)


def _is_sequence(annotation: Any) -> tuple[bool, bool]:
    """(may be a list, may also be a scalar) for a field annotation."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _is_sequence(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        kinds = [_is_sequence(a) for a in typing.get_args(annotation) if a is not type(None)]
        seq = any(k[0] for k in kinds)
        scalar = any(not k[0] or k[1] for k in kinds)
        return seq, seq and scalar
    import collections.abc

    return origin in _SEQUENCE_ORIGINS or origin is collections.abc.Sequence, False


def parse_value(model: type[BaseModel], name: str, raw: str) -> Any:
    """A command-line string for field ``name`` of ``model``, shaped so pydantic can validate it.

    Lists are written ``a,b,c``; JSON (``[...]``, ``{...}``) is read as JSON; everything else is
    passed as text and converted by pydantic in its normal (lax) mode: numbers, true/false, names.
    """
    text = raw.strip()
    if text[:1] in "[{":
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            pass
    info = model.model_fields.get(name)
    if info is None:
        return text  # pydantic reports the unknown field
    is_seq, also_scalar = _is_sequence(info.annotation)
    if is_seq and (not also_scalar or "," in text):
        return [t.strip() for t in text.split(",") if t.strip()]
    return text


def _pairs(items: Sequence[str] | None, flag: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"{flag} {item!r}: write name=value")
        out[name.strip()] = value
    return out


def _field_errors(model: type[BaseModel], exc: ValidationError, prefix: str, given: dict[str, str]) -> list[str]:
    from labs.base import field_meta

    lines = []
    for e in exc.errors():
        loc = [str(p) for p in e.get("loc", ())]
        name = loc[0] if loc else ""
        msg = "unknown name" if e.get("type") == "extra_forbidden" else e.get("msg", "invalid")
        if name in model.model_fields:
            unit = field_meta(model, name).get("unit")
            if unit and unit != "-":
                msg += f" (unit {unit})"
        elif e.get("type") == "extra_forbidden":
            msg += f"; valid: {', '.join(model.model_fields)}"
        shown = f" = {given[name]!r}" if name in given else ""
        lines.append(f"{'.'.join([prefix, *loc])}{shown}: {msg}")
    return lines


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    try:
        import numpy as np

        if isinstance(value, np.floating):
            return f"{float(value):.6g}"
    except ImportError:  # pragma: no cover
        pass
    return str(value)


def metrics_table(metrics: dict) -> str:
    rows = [("metric", "value", "unit", "description")]
    for name, m in metrics.items():
        text = m.label + (f" ({m.note})" if m.note else "")
        rows.append((name, _fmt(m.value), m.unit or "-", text))
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = []
    for r in rows:
        lines.append(f"{r[0]:<{widths[0]}}  {r[1]:>{widths[1]}}  {r[2]:<{widths[2]}}  {r[3]}".rstrip())
    return "\n".join(lines)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "data"


def csv_paths(path: Path, datasets: list) -> list[Path]:
    """One file per dataset: ``path`` for one, ``<stem>-<name>[-<label>]<suffix>`` for several."""
    if len(datasets) <= 1:
        return [path]
    out: list[Path] = []
    for i, d in enumerate(datasets):
        tag = _slug(d.name + (f"-{d.label}" if d.label else ""))
        candidate = path.with_name(f"{path.stem}-{tag}{path.suffix or '.csv'}")
        if candidate in out:
            candidate = path.with_name(f"{path.stem}-{i + 1}-{tag}{path.suffix or '.csv'}")
        out.append(candidate)
    return out


def cmd_run(args: argparse.Namespace) -> int:
    import labs
    from labs.base import LabError, Result

    try:
        lab = labs.get_lab(args.lab)
        experiment = lab.experiment(args.experiment)
    except LabError as exc:
        return _fail(str(exc), 2)
    try:
        raw_params = _pairs(args.param, "-p")
        raw_inputs = _pairs(args.input, "-i")
    except ValueError as exc:
        return _fail(str(exc), 2)
    params = {k: parse_value(lab.parameters, k, v) for k, v in raw_params.items()}
    inputs = {k: parse_value(experiment.inputs, k, v) for k, v in raw_inputs.items()}
    problems: list[str] = []
    try:
        p = lab.validate_parameters(params)
    except ValidationError as exc:
        problems += _field_errors(lab.parameters, exc, "parameters", raw_params)
    try:
        i = experiment.inputs.model_validate(inputs)
    except ValidationError as exc:
        problems += _field_errors(experiment.inputs, exc, "inputs", raw_inputs)
    if problems:
        print("error: invalid value(s):", file=sys.stderr)
        for line in problems:
            print(f"  {line}", file=sys.stderr)
        return 2
    try:
        result: Result = experiment.run(p, i, lambda _f: None)
    except LabError as exc:
        return _fail(str(exc), 2)
    except Exception as exc:  # noqa: BLE001 - a crashed model: say what happened, exit 1
        return _fail(f"the run failed: {type(exc).__name__}: {exc}")

    from backend.results import data_csv, summarize

    written: list[str] = []
    if args.csv:
        if not result.datasets:
            print("note: this experiment returned no datasets; no CSV written", file=sys.stderr)
        for path, d in zip(csv_paths(Path(args.csv), result.datasets), result.datasets):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(data_csv(Result(datasets=[d])), encoding="utf-8")
            written.append(f"wrote {path} ({d.x.values.size} rows: {d.x.name}, "
                           + ", ".join(s.name for s in d.series) + ")")
    if args.json:
        doc = {"lab": lab.id, "experiment": experiment.id, "model_version": lab.version,
               "parameters": p.model_dump(mode="json"), "inputs": i.model_dump(mode="json"), **summarize(result)}
        print(json.dumps(doc, indent=2))
        for line in written:
            print(line, file=sys.stderr)
        return 0
    print(f"{lab.title} / {experiment.title}  (lab {lab.id} v{lab.version})")
    print()
    print(metrics_table(result.metrics) if result.metrics else "(no metrics)")
    for message in result.messages:
        print(f"note: {message}")
    for line in written:
        print(line)
    return 0


# --------------------------------------------------------------------------------------------
# argument parsing
# --------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vdlab", description="Virtual vehicle-dynamics labs: server and tools.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def database(p: argparse.ArgumentParser) -> None:
        p.add_argument("--database", metavar="URL", help="SQLAlchemy URL (overrides VDLAB_DATABASE_URL)")

    serve = sub.add_parser("serve", help="run the web service (applies pending migrations first)")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    database(serve)
    serve.add_argument("--workers", type=int, metavar="N", help="simulation worker processes (VDLAB_WORKERS)")
    serve.add_argument("--proxy-headers", action="store_true",
                       help="trust X-Forwarded-For from --forwarded-allow-ips (behind a reverse proxy)")
    serve.add_argument("--forwarded-allow-ips", default="127.0.0.1", metavar="IPS")
    serve.add_argument("--max-header-bytes", type=int, default=MAX_HEADER_BYTES, metavar="N",
                       help=f"largest request line + headers accepted (default {MAX_HEADER_BYTES})")
    serve.set_defaults(func=cmd_serve)

    worker = sub.add_parser("worker", help="execute runs from the queue (VDLAB_QUEUE_URL) on this machine",
                            description="Starts N long-lived simulation processes that take runs from the queue, "
                                        "one at a time each. SIGTERM or Ctrl+C: finish the current runs, then stop "
                                        "(a second one: stop at once).")
    worker.add_argument("--queue-url", metavar="URL", help="redis://HOST:PORT/DB (overrides VDLAB_QUEUE_URL)")
    worker.add_argument("--database-url", "--database", dest="database", metavar="URL",
                        help="SQLAlchemy URL of the database the web processes use (overrides VDLAB_DATABASE_URL)")
    worker.add_argument("-n", "--workers", type=int, default=1, metavar="N", help="simulation processes (default 1)")
    worker.add_argument("--burst", action="store_true", help="stop once the queue is empty")
    worker.set_defaults(func=cmd_worker)

    demo = sub.add_parser("demo", help="seed the demo course VD101 (idempotent) and print its accounts")
    database(demo)
    demo.set_defaults(func=cmd_demo)

    user = sub.add_parser("user", help="manage accounts")
    user_sub = user.add_subparsers(dest="user_command", required=True, metavar="ACTION")

    def password_options(p: argparse.ArgumentParser) -> None:
        group = p.add_mutually_exclusive_group()
        group.add_argument("--password", metavar="PW", help="the password (default: generate and print one)")
        group.add_argument("--password-stdin", action="store_true", help="read the password from the first line of stdin")

    add = user_sub.add_parser("add", help="create an account")
    add.add_argument("name", metavar="NAME", help="the username")
    add.add_argument("--role", required=True, choices=["admin", "teacher", "student"])
    add.add_argument("--full-name", metavar="TEXT", help="the person's name")
    add.add_argument("--email")
    password_options(add)
    database(add)
    add.set_defaults(func=cmd_user_add)

    setpw = user_sub.add_parser("set-password", help="set a new password (signs the user out everywhere)")
    setpw.add_argument("name", metavar="NAME", help="the username")
    password_options(setpw)
    database(setpw)
    setpw.set_defaults(func=cmd_user_set_password)

    run = sub.add_parser("run", help="run one experiment headless (no server, no database) and print its metrics",
                         description="Values: numbers, true/false, names; lists as a,b,c; JSON also works.")
    run.add_argument("lab", metavar="LAB")
    run.add_argument("experiment", metavar="EXPERIMENT")
    run.add_argument("-p", "--param", action="append", metavar="NAME=VALUE", help="a lab parameter (repeatable)")
    run.add_argument("-i", "--input", action="append", metavar="NAME=VALUE", help="an experiment input (repeatable)")
    run.add_argument("--csv", metavar="FILE", help="write the dataset (one file per dataset when several) as CSV")
    run.add_argument("--json", action="store_true", help="print the result summary as JSON instead of a table")
    run.set_defaults(func=cmd_run)

    from backend.lti.cli import add_lti_commands

    add_lti_commands(sub, database)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Every command's output masked: its own lines name URLs through mask_url, log records pass the
    MaskingFilter, and an unexpected error is printed as a masked traceback (a library's message may
    quote the URL it was given, e.g. SQLAlchemy's "Could not parse SQLAlchemy URL from string ...")."""
    args = build_parser().parse_args(argv)
    mask_logging()
    try:
        return args.func(args)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception:  # noqa: BLE001
        import traceback

        print(mask_secrets(traceback.format_exc()), file=sys.stderr, end="")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
