"""Trim, linearisation and the analyses of the linear model (modes, isolability).

The package exports nothing itself (its module ``trim`` would hide a function of that name);
``from uav_fdi import trim, linearize, trim_and_linearize`` is the short way.  Its modules
(each has an ``__all__``):

* :mod:`.trim` -- :func:`~uav_fdi.linear.trim.trim`, :class:`~uav_fdi.linear.trim.TrimPoint`;
  :mod:`.jsbsim_trim` (JSBSim's FGTrim) and :mod:`.fault_trim` (with a failed actuator held);
* :mod:`.linearize` -- :func:`~uav_fdi.linear.linearize.linearize`,
  :func:`~uav_fdi.linear.linearize.trim_and_linearize`, :class:`~uav_fdi.linear.linearize.LinearModel`
  and the committed trim files;
* :mod:`.appendix_c` -- the UAV paper's analytic Jacobians;
* :mod:`.stock_jsbsim` -- trim and linearise an imported stock JSBSim model (m actuators);
* :mod:`.modes`, :mod:`.isolability` -- named flight modes, structural isolability of any actuator set.
"""

__all__: list[str] = []
