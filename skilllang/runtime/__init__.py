"""skilllang.runtime."""
