"""skilllang.syntax."""
