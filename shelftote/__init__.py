"""shelftote: the MIT-Princeton APC 2016 / ARC 2017 benchmarks as a Python toolkit.

Core package: data model, canonical (BOP scenewise) IO, importers of the original formats, the object
catalogue, geometry and the `shelftote` CLI. It imports none of `eval`, `generators`, `baselines`, `annotate`; its Python API (`evaluate`, `train`,
`generate`: shelftote/api.py) reaches them through entry points.
"""

from .api import evaluate, generate, train

__version__ = "0.1.0"
__all__ = ["evaluate", "generate", "train"]
