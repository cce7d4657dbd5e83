"""skilllang.fuzzy."""
