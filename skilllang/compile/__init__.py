"""skilllang.compile."""
