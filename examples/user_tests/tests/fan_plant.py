"""The user's own plant models: plain Python, independent of sdpgen."""

import math


def fan(k, y_past, u_past):
    """The fan as identified: y_k = (0.8 - 0.1 tanh y_{k-2}) y_{k-1} + (0.5 + 0.2 exp(-u_{k-3}^2)) u_{k-2}."""
    a1 = -0.8 + 0.1 * math.tanh(y_past[1])
    b = 0.5 + 0.2 * math.exp(-u_past[2] ** 2)
    return -a1 * y_past[0] + b * u_past[1]


def worn_fan(k, y_past, u_past):
    """The same fan with a 10 % weaker drive: model mismatch."""
    return fan(k, y_past, [0.9 * u for u in u_past[:3]])
