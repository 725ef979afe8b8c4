"""``vdlab lti ...``: register a platform, list them with the tool's URLs, send queued scores."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Callable

from backend.config import Settings


def _settings(args: argparse.Namespace) -> Settings:
    return Settings(**({"database_url": args.database} if getattr(args, "database", None) else {}))


def cmd_add_platform(args: argparse.Namespace) -> int:
    from backend.db.session import init_database
    from backend.errors import ApiError
    from backend.lti import platforms

    sessionmaker = init_database(_settings(args).database_url)
    with sessionmaker() as db:
        try:
            row, created = platforms.add_platform(
                db, issuer=args.issuer, client_id=args.client_id, auth_login_url=args.auth_login_url,
                auth_token_url=args.auth_token_url, jwks_url=args.jwks_url, deployment_ids=args.deployment_id or [],
                name=args.name or "", auth_audience=args.auth_audience)
        except ApiError as exc:
            print(f"error: {exc.detail}", file=sys.stderr)
            return 2 if exc.status_code == 422 else 1
        db.commit()
        print(f"{'registered' if created else 'updated'} platform {row.id}: {row.issuer} (client id {row.client_id}); "
              f"deployments: {', '.join(row.deployment_ids)}")
    if args.tool_url:
        for k, v in platforms.tool_urls(args.tool_url).items():
            print(f"  {k}: {v}")
    return 0


def cmd_list_platforms(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from backend.db.session import init_database
    from backend.db.tables import LtiPlatform
    from backend.lti import platforms

    sessionmaker = init_database(_settings(args).database_url)
    with sessionmaker() as db:
        rows = [platforms.platform_dict(p) for p in db.scalars(select(LtiPlatform).order_by(LtiPlatform.id))]
    print(json.dumps(rows, indent=2, default=str))
    return 0


def cmd_send_scores(args: argparse.Namespace) -> int:
    import types

    from backend.db.session import init_database
    from backend.lti import services
    from backend.lti.adapter import http_session

    sessionmaker = init_database(_settings(args).database_url)
    with sessionmaker() as db:
        out = services.deliver_due(db, http_session(types.SimpleNamespace()))
        db.commit()
    print(f"sent {out['sent']}, to retry {out['retry']}, failed {out['failed']}")
    return 0 if not out["failed"] else 1


def add_lti_commands(sub, database: Callable[[argparse.ArgumentParser], None]) -> None:
    lti = sub.add_parser("lti", help="LTI 1.3: register LMS platforms, send queued scores")
    lti_sub = lti.add_subparsers(dest="lti_command", required=True, metavar="ACTION")
    add = lti_sub.add_parser("add-platform", help="register an LMS (or update it: same issuer and client id)",
                             description="The values come from the LMS's tool registration; see docs/LTI.md.")
    add.add_argument("--issuer", required=True, help="the platform's iss, e.g. https://canvas.instructure.com")
    add.add_argument("--client-id", required=True)
    add.add_argument("--auth-login-url", required=True, help="OIDC authorisation endpoint")
    add.add_argument("--auth-token-url", required=True, help="OAuth2 token endpoint")
    add.add_argument("--jwks-url", required=True, help="the platform's public keys")
    add.add_argument("--deployment-id", action="append", metavar="ID", help="a deployment id (repeatable)")
    add.add_argument("--auth-audience", help="audience of the token request when it is not the token URL")
    add.add_argument("--name", help="a name for people")
    add.add_argument("--tool-url", metavar="URL", help="vdlab's public URL: print the values to paste into the LMS")
    database(add)
    add.set_defaults(func=cmd_add_platform)
    ls = lti_sub.add_parser("list-platforms", help="print the registered platforms as JSON")
    database(ls)
    ls.set_defaults(func=cmd_list_platforms)
    send = lti_sub.add_parser("send-scores", help="send the scores that are due to the LMS (AGS)")
    database(send)
    send.set_defaults(func=cmd_send_scores)
