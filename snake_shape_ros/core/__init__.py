"""ROS-free core of snake_shape_ros: Tanaka & Tanaka's shape control method.

Model convention (used by every module here, by the bridge and by the tests)
----------------------------------------------------------------------------
- There are n yaw joints and n + 1 links, each ``2 l`` long.  Yaw joint i (i = 1..n) joins
  link i and link i + 1.  Wheel pair i sits at the centre of link i + 1.  Link 1, the head,
  has no wheel.
- The head point ``(x0, y0)`` is the centre of link 1 and ``theta0`` its yaw;
  ``w = [x0, y0, theta0]``.  ``theta_i = theta0 + phi_1 + ... + phi_i`` is the yaw of link
  i + 1, so a positive ``phi_i`` turns link i + 1 counter-clockwise relative to link i.
- The centre of link i + 1 is ``p_i = p_{i-1} - l (e(theta_{i-1}) + e(theta_i))`` with
  ``e(a) = (cos a, sin a)`` and ``p_0 = (x0, y0)``: the body trails behind the head.
- A grounded wheel i has no velocity of ``p_i`` along ``n_i = (-sin theta_i, cos theta_i)``,
  which gives ``A w_dot = B u`` of the paper's (1) with ``u = phi_dot``.
- Self-distance ``d_{i,j} = |p_i - p_j|``, for links that can touch (``|i - j| >= 3``).

Units are SI throughout: metres, radians, seconds.  Arrays of states may carry leading batch
axes (for example one per candidate mode), which the mode selection uses to predict every
candidate at once with the same code that computes the controller's own input.
"""

from snake_shape_ros.core import kernel_cache as _kernel_cache

# Before any kernel module is imported: numba's cache is keyed on all core sources.
KERNEL_CACHE_DIR = _kernel_cache.configure()
