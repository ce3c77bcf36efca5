"""Raw SQL and schema inspection for the migration tests: they look at a database below the
ORM, whose models follow the head revision, not the one under test."""

from __future__ import annotations

import re
import uuid

from sqlalchemy import inspect, text

from storage.db.engine import create_database_engine


def execute(url: str, statement: str, **values: object) -> list[tuple]:
    """Run one statement in its own transaction; its rows, if it returns any."""
    engine = create_database_engine(url)
    try:
        with engine.begin() as tx:
            result = tx.execute(text(statement), values)
            return [tuple(r) for r in result] if result.returns_rows else []
    finally:
        engine.dispose()


def columns(url: str, table: str) -> set[str]:
    engine = create_database_engine(url)
    try:
        return {c["name"] for c in inspect(engine).get_columns(table)}
    finally:
        engine.dispose()


def tables(url: str) -> set[str]:
    """Every table but alembic's own."""
    engine = create_database_engine(url)
    try:
        return set(inspect(engine).get_table_names()) - {"alembic_version"}
    finally:
        engine.dispose()


def checked_values(url: str, table: str, column: str) -> set[str]:
    """The values the CHECK constraint on ``table.column`` allows, as the database reports it."""
    engine = create_database_engine(url)
    try:
        checks = inspect(engine).get_check_constraints(table)
    finally:
        engine.dispose()
    found = [c["sqltext"] for c in checks
             if re.search(rf"\b{column}\b", c["sqltext"]) and "'" in c["sqltext"]]
    assert len(found) == 1, checks
    return set(re.findall(r"'([^']*)'", found[0]))


def uuid_key(url: str, value: uuid.UUID) -> str:
    """A UUID as a raw statement must write it (SQLite stores the hex)."""
    return value.hex if url.startswith("sqlite") else str(value)
