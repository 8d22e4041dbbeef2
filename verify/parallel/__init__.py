"""The execution layer of the tree-shaped stages: in process, on a local Dask cluster, or on a
running one (:mod:`verify.parallel.engine`). It imports nothing of the toolkit but its errors, and
Dask only when a Dask engine is asked for."""

from verify.parallel.engine import HOLE, DaskEngine, Engine, InProcess, Pending, Shared, chunked, open_engine, split_forest

__all__ = ["HOLE", "DaskEngine", "Engine", "InProcess", "Pending", "Shared", "chunked", "open_engine", "split_forest"]
