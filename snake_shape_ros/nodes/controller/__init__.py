"""The parts of the ``controller`` node, one responsibility per module.

- :mod:`.node`: the node class :class:`~.node.ShapeControllerNode`: parameters, callback groups,
  the action server, the control timer and the safe stop;
- :mod:`.goals`: the goal life cycle: accept, preview, start, cancel, preempt, end, result;
- :mod:`.evidence`: what the node measures of a running goal, for the acceptance check;
- :mod:`.control_loop`: one controller step per period, its feedback and its log lines;
- :mod:`.topics`: the topic I/O: sensor subscriptions with their staleness checks, the command,
  status and marker publishers;
- :mod:`.selection`: the core controller per method and the worker thread that runs the mode
  selection one period ahead;
- :mod:`.heap`: the garbage collector kept out of the control ticks (collect and freeze at rest).

The entry point stays :func:`snake_shape_ros.nodes.controller_node.main`.
"""
