"""The shared store: PostgreSQL through psycopg 3 and its connection pool.

Several API processes, on one machine or many, use one database. Each write is one
transaction on a connection from the pool; the conflict check of a new version is one
conditional ``UPDATE``, so two processes changing one scene end in one winner. The pool checks
each connection as it hands it out, so a restarted server costs the requests in flight at that
moment, not the process: they are answered 503 and later ones get fresh connections.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from service.migrations import migrate
from service.records import StoreRefused, StoreUnavailable
from service.store import Store, without_password

try:
    import psycopg
    from psycopg.rows import dict_row
    from psycopg_pool import ConnectionPool, PoolTimeout
except ImportError as error:  # pragma: no cover - the extra is missing
    raise StoreUnavailable(
        "RFVOL_DATABASE names PostgreSQL, which needs psycopg: pip install 'rfvol[postgresql]'"
    ) from error

__all__ = ["CONNECT_TIMEOUT", "PostgresStore"]

_log = logging.getLogger("rfvol.service")

CONNECT_TIMEOUT = 10.0
"""Default seconds to wait for the server at start-up, and for a working connection afterwards."""


class _Connection:
    """A pooled psycopg connection speaking the store's ``?`` placeholders, with an optional trace."""

    def __init__(self, connection: psycopg.Connection[Any], trace: Callable[[str], object] | None) -> None:
        self._connection = connection
        self._trace = trace

    def execute(self, sql: str, args: tuple[Any, ...] = ()) -> Any:
        if self._trace is not None:
            self._trace(sql)
        if not args:
            return self._connection.execute(sql)
        return self._connection.execute(sql.replace("%", "%%").replace("?", "%s"), args)  # a literal % kept


class PostgresStore(Store):
    """PostgreSQL-backed store.

    Parameters
    ----------
    url : str
        ``postgresql://user:password@host:port/name``.
    plans_kept : int, optional
        Plans kept per scene; adding one beyond drops the oldest (default: all).
    pool_size : int
        Most connections held open (at least one stays open).
    timeout : float
        Seconds to wait for the server at start-up, and for a working connection afterwards
        (a request that waits longer is answered 503).

    Raises
    ------
    StoreUnavailable
        When no server answers within ``timeout``, naming ``RFVOL_DATABASE`` and psycopg's
        reason (the password left out).
    """

    dialect = "postgresql"
    _plan_order = "seq"
    _now = "CAST(extract(epoch FROM clock_timestamp()) AS DOUBLE PRECISION)"
    shared = True
    _missing_parent = (psycopg.errors.ForeignKeyViolation,)
    # new versions take ROW EXCLUSIVE on spec_parts: the sweep waits for those in flight, then sees them
    _sweep_lock = "LOCK TABLE spec_parts IN SHARE ROW EXCLUSIVE MODE"

    def __init__(
        self, url: str, *, plans_kept: int | None = None, pool_size: int = 10, timeout: float = CONNECT_TIMEOUT
    ) -> None:
        self.plans_kept = plans_kept
        self.url = url
        self.timeout = timeout
        self._trace: Callable[[str], object] | None = None
        try:  # one direct connection first: its error says why (refused, unknown host, bad password)
            psycopg.connect(url, connect_timeout=max(1, round(timeout))).close()
        except (psycopg.Error, ValueError) as error:
            raise StoreUnavailable(
                f"RFVOL_DATABASE {without_password(url)!r}: cannot connect to PostgreSQL ({_reason(error)})"
            ) from error
        self._pool = ConnectionPool(
            url,
            min_size=1,
            max_size=max(1, pool_size),
            kwargs={"autocommit": True, "row_factory": dict_row},
            check=ConnectionPool.check_connection,
            timeout=timeout,
            open=False,
        )
        try:
            self._pool.open(wait=True, timeout=timeout)
            with self._write() as db:
                migrate(db, self.dialect)
        except BaseException:
            self._pool.close()
            raise

    def close(self) -> None:
        """Close the pool and its connections."""
        self._pool.close()

    def location(self) -> str:
        """The database URL without its password."""
        return without_password(self.url)

    @contextmanager
    def traced(self, callback: Callable[[str], object]) -> Iterator[None]:
        """Pass the text of every SQL statement the store runs to ``callback`` while the block runs."""
        self._trace = callback
        try:
            yield
        finally:
            self._trace = None

    @contextmanager
    def _connection(self) -> Iterator[psycopg.Connection[Any]]:
        """A connection from the pool; a lost server is :class:`StoreUnavailable`, not psycopg's error."""
        try:
            with self._pool.connection() as connection:
                yield connection
        except (psycopg.OperationalError, psycopg.InterfaceError) as error:  # a lost server or connection
            _log.warning("PostgreSQL at %s: %s", self.location(), _reason(error))  # the reason stays in the log
            raise StoreUnavailable("the database did not answer; retry shortly") from error
        except PoolTimeout as error:
            raise StoreUnavailable(f"no working database connection within {self.timeout:g} s") from error
        except psycopg.DataError as error:  # text PostgreSQL cannot hold: a NUL character
            raise StoreRefused(f"the database cannot store or look up this text ({_reason(error)})") from error

    @contextmanager
    def _write(self) -> Iterator[_Connection]:
        """One transaction: committed when the block ends, rolled back if it raises."""
        with self._connection() as connection, connection.transaction():
            yield _Connection(connection, self._trace)

    @contextmanager
    def _reading(self) -> Iterator[_Connection]:
        """A read-only snapshot: a scene and its spec's parts are read as of one moment."""
        with self._connection() as connection, connection.transaction():
            connection.execute("SET TRANSACTION ISOLATION LEVEL REPEATABLE READ READ ONLY")
            yield _Connection(connection, self._trace)


def _reason(error: BaseException) -> str:
    """The message of a psycopg error, on one line."""
    return " ".join(str(error).split()) or type(error).__name__
