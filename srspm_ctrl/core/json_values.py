"""Plain JSON values of what the toolkit reports (summaries, reports, tables).

>>> import numpy as np
>>> jsonable({"peak": np.float64(2.5), "n": np.int64(3), "bad": float("nan"), "pose": np.zeros(2)})
{'peak': 2.5, 'n': 3, 'bad': None, 'pose': [0.0, 0.0]}
"""

import math

import numpy as np

__all__ = ["jsonable"]


def jsonable(value):
    """Plain JSON types of a summary value (numpy scalars and arrays, tuples); non-finite floats become None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, complex):
        return [value.real, value.imag]
    return value
