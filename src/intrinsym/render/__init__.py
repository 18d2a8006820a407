"""Pictures of a detection run (optional: needs matplotlib, and pyvista for meshes).

Not imported by ``import intrinsym``; install with ``pip install intrinsym[render]``.
"""

from .figures import render_figures
from .saved import pictures, render_saved

__all__ = ["pictures", "render_figures", "render_saved"]
