"""
The reference of the ABS study: the ideal stop, braking at peak friction all the way.

One place for gravity and the ideal braking distance, used by the ABS wheel (its
``plant_info``) and by the metrics (``distance_ratio``).
"""

__all__ = ['G', 'ideal_distance']

#: gravitational acceleration g in m/s^2 (normal force N = m g)
G = 9.81


def ideal_distance(v0, v_stop, mu_max, g=G):
    """
    Return the braking distance at constant peak friction, (v0^2 - v_stop^2)/(2 g mu_max).

    Parameters
    ----------
    v0, v_stop : float
        Initial and stop speed in m/s.
    mu_max : float
        Peak friction coefficient.
    g : float
        Gravity in m/s^2.

    Returns
    -------
    float
        Distance in m.

    """
    return (v0 ** 2 - v_stop ** 2) / (2.0 * g * mu_max)
