"""A user's driver module that raises on import."""

raise RuntimeError("this module is broken")
