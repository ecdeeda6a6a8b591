"""The study's storage: Optuna's RDB storage on a database URL (SQLite by default), opened with one clear error."""

from __future__ import annotations

from typing import Any

from ..errors import VGNavError


class StudyError(VGNavError):
    """A study that cannot be made, found, resumed or read: bad budget or storage, another definition, no trials."""


def shown_url(url: str) -> str:
    """The URL as shown to a user: any password replaced by ***."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:                   # not a URL at all: shown as given, without anything after an '@'
        return url.rsplit("@", 1)[-1]


def open_storage(url: str) -> Any:
    """Optuna's RDBStorage on `url` (e.g. sqlite:////abs/tune.db, postgresql://user@host/db); StudyError when the
    database cannot be opened."""
    import optuna

    if not isinstance(url, str) or "://" not in url:
        raise StudyError(f"storage {url!r} is not a database URL (e.g. sqlite:///tune.db or postgresql://host/db)")
    try:
        return optuna.storages.RDBStorage(url)
    except Exception as exc:            # sqlalchemy's and the driver's errors: their first line says why
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise StudyError(f"storage {shown_url(url)} cannot be opened: {why[:300]}") from None
