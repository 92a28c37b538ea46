"""``laseralign token create [--name N] [--role viewer|operator|admin] [--db URL]``: make a bearer token
for the API: viewer reads, operator runs jobs, admin also connects devices and manages webhooks."""

from __future__ import annotations


def _create(args) -> int:
    from backend.settings import Settings
    from backend.storage.db import make_engine, make_sessionmaker
    from backend.storage.repo import Repo

    settings = Settings(**({"db_url": args.db} if args.db else {}))
    repo = Repo(make_sessionmaker(make_engine(settings.db_url)))
    print(repo.create_token(args.name, args.role))
    return 0


def register(sub) -> None:
    p = sub.add_parser("token", help="API tokens")
    tsub = p.add_subparsers(dest="token_cmd", required=True)
    c = tsub.add_parser("create", help="create a bearer token and print it (stored hashed)")
    c.add_argument("--name", default="operator")
    c.add_argument("--role", choices=("viewer", "operator", "admin"), default="operator",
                   help="viewer: read; operator: also run jobs (default); admin: also devices and webhooks")
    c.add_argument("--db", default=None, help="database URL (default: the service's)")
    c.set_defaults(func=_create)
