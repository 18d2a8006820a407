"""Pictures of a detection run (optional: needs matplotlib, and pyvista for meshes).

Not imported by ``import intrinsym``; install with ``pip install intrinsym[render]``.
"""

from .figures import render_figures

__all__ = ["render_figures"]
