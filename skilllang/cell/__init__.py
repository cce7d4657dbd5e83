"""skilllang.cell."""
