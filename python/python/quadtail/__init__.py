"""quadtail: the whole-body dynamics of a quadruped with a robotic tail.

``Model("usrt")`` (or ``Model.from_file(path)``) evaluates the dynamics in
q-space, the base in the exact or the paper's kinematics, by the generated
code (default) or the reference model. Every function takes numpy float64
arrays of one state, shape (n,), or of a batch, shape (B, n), which runs in
parallel over the cores with the interpreter released.
"""

from ._quadtail import Model, __version__

__all__ = ["Model", "__version__"]
