r"""
The reference of the ABS study: the ideal stop, braking at peak friction all the way.

One place for gravity and the ideal braking distance, used by the ABS wheel (its
``plant_info``) and by the metrics (``distance_ratio``).  At peak friction the speed falls
as :math:`d(v^2)/ds = -2 g \mu_{max}`, so the ideal distance from v0 to v_stop is
:math:`(v_0^2 - v_{stop}^2)/(2 g \mu_{max})`; when the road changes after
``change_distance`` metres to a peak :math:`\mu_2`, the ideal is piecewise: the first road
until :math:`s_c` (speed :math:`v_c^2 = v_0^2 - 2 g \mu_1 s_c`), then
:math:`s_c + (v_c^2 - v_{stop}^2)/(2 g \mu_2)`; the first formula alone if the ideal stop
comes before :math:`s_c`.
"""

__all__ = ['G', 'ideal_distance']

#: gravitational acceleration g in m/s^2 (normal force N = m g)
G = 9.81


def ideal_distance(v0, v_stop, mu_max, g=G, change_distance=0.0, mu_after=None):
    """
    Return the braking distance at peak friction, piecewise when the road changes.

    Parameters
    ----------
    v0, v_stop : float
        Initial and stop speed in m/s.
    mu_max : float
        Peak friction coefficient (of the first road).
    g : float
        Gravity in m/s^2.
    change_distance : float
        Distance (m) after which the road changes (0: never).
    mu_after : float, optional
        Peak friction of the road after the change.

    Returns
    -------
    float
        Distance in m: (v0^2 - v_stop^2)/(2 g mu_max) without a change.

    """
    if not change_distance or mu_after is None:
        return (v0 ** 2 - v_stop ** 2) / (2.0 * g * mu_max)
    v_change_sq = v0 ** 2 - 2.0 * g * mu_max * change_distance      # v_c^2 at s_c
    if v_change_sq <= v_stop ** 2:                                 # stopped before s_c
        return (v0 ** 2 - v_stop ** 2) / (2.0 * g * mu_max)
    return change_distance + (v_change_sq - v_stop ** 2) / (2.0 * g * mu_after)
