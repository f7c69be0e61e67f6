"""Alias of :mod:`snake_shape_ros.apps.benchmark`: ``python -m snake_shape_ros.benchmark`` still runs.

The command line moved to ``python -m snake_shape_ros.apps.benchmark`` (console script ``benchmark``); this
alias prints that notice and runs it.  It will be removed in a later release.
"""

import sys

from snake_shape_ros.apps.benchmark import main

if __name__ == '__main__':
    print(
        'note: python -m snake_shape_ros.benchmark is now python -m snake_shape_ros.apps.benchmark',
        file=sys.stderr,
    )
    sys.exit(main())
