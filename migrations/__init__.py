"""Alembic migrations of Tandem's database (run them with ``tandem db upgrade``)."""
