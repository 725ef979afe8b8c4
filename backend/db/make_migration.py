"""Developer tool: autogenerate a migration from tables.py against a scratch database.

    .venv/bin/python -m backend.db.make_migration "what changed"
"""

import sys
import tempfile
from pathlib import Path

from alembic import command

from backend.db.session import alembic_config


def main() -> None:
    message = sys.argv[1] if len(sys.argv) > 1 else "schema change"
    with tempfile.TemporaryDirectory() as tmp:
        cfg = alembic_config(f"sqlite:///{Path(tmp) / 'scratch.db'}")
        command.upgrade(cfg, "head")
        command.revision(cfg, message=message, autogenerate=True)


if __name__ == "__main__":
    main()
