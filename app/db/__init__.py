"""Storage: SQLAlchemy 2 models, the engine and sessions, and migrations on start."""
