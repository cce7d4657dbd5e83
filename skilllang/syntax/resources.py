"""Find the data files (grammar, example skills) in an installed wheel or in the source tree."""

from __future__ import annotations

from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # .../skilllang
REPO_ROOT = PACKAGE_ROOT.parent  # the source tree, for an editable install


def data_candidates(relative: str, package_root: Path, repo_root: Path) -> tuple[Path, Path]:
    """Where `relative` (e.g. "grammar/skill.lark") may live, in lookup order.

    A wheel carries the top-level folders as skilllang/_data/<folder> (pyproject force-include);
    an editable install only has the repository's top-level folders."""
    return (package_root / "_data" / relative, repo_root / relative)


def data_path(
    relative: str, package_root: Path = PACKAGE_ROOT, repo_root: Path = REPO_ROOT
) -> Path:
    """The first existing candidate for `relative`, or FileNotFoundError naming all tried."""
    candidates = data_candidates(relative, package_root, repo_root)
    for candidate in candidates:
        if candidate.exists():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"skilllang data file {relative!r} not found (tried {tried})")
