"""Alias of :mod:`snake_shape_ros.apps.demo`: ``python -m snake_shape_ros.demo`` still runs.

The command line moved to ``python -m snake_shape_ros.apps.demo`` (console script ``demo``); this
alias prints that notice and runs it.  It will be removed in a later release.
"""

import sys

from snake_shape_ros.apps.demo import main

if __name__ == '__main__':
    print('note: python -m snake_shape_ros.demo is now python -m snake_shape_ros.apps.demo', file=sys.stderr)
    sys.exit(main())
