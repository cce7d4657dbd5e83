"""skilllang.fuzzy: B-spline fuzzy controllers, learning rules and vertex files (numpy only)."""

from skilllang.fuzzy.controller import Controller, Firing, expand_marginal, vertices_from_rules
from skilllang.fuzzy.learning import Learner, LearningRule, written_bounds
from skilllang.fuzzy.partition import Partition
from skilllang.fuzzy.store import (
    VertexFile,
    VertexFileError,
    load_vertex_file,
    load_vertices,
    save_vertices,
)

__all__ = [
    "Controller",
    "Firing",
    "Learner",
    "LearningRule",
    "Partition",
    "VertexFile",
    "VertexFileError",
    "expand_marginal",
    "load_vertex_file",
    "load_vertices",
    "save_vertices",
    "vertices_from_rules",
    "written_bounds",
]
