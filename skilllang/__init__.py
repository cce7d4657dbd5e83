"""skilllang: robot assembly skills as learning B-spline fuzzy controllers."""
