"""Alias of :mod:`snake_shape_ros.apps.plots`: ``python -m snake_shape_ros.plots`` still runs.

The command line moved to ``python -m snake_shape_ros.apps.plots`` (console script ``plots``); this
alias prints that notice and runs it.  It will be removed in a later release.
"""

import sys

from snake_shape_ros.apps.plots import main

if __name__ == '__main__':
    print(
        'note: python -m snake_shape_ros.plots is now python -m snake_shape_ros.apps.plots', file=sys.stderr
    )
    sys.exit(main())
