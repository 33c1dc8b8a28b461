"""The one percentile helper: p50, p99 and max of samples, as the diagnostics, the session
report and the link's status quote them (numpy's linear interpolation between ranks)."""

import numpy as np


def percentiles(samples, scale: float = 1.0) -> dict:
    """{'p50', 'p99', 'max'} of `samples` times `scale`; nan each when there are none."""
    values = np.asarray(samples, dtype=float)
    if not values.size:
        return {'p50': float('nan'), 'p99': float('nan'), 'max': float('nan')}
    p50, p99 = np.percentile(values, [50, 99])
    return {'p50': float(p50) * scale, 'p99': float(p99) * scale,
            'max': float(values.max()) * scale}
