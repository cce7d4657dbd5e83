"""skilllang.record."""
