"""nbvplan: next-best-view planning for 3D reconstruction (VIN-NBV and its baselines)."""

from .errors import InputError, MeshError, NbvplanError, OutputExistsError, PlanningError

__version__ = "0.1.0"

__all__ = ["NbvplanError", "InputError", "MeshError", "OutputExistsError", "PlanningError", "__version__"]
