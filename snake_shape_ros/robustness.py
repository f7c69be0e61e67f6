"""Alias of :mod:`snake_shape_ros.apps.robustness`: ``python -m snake_shape_ros.robustness`` still runs.

The command line moved to ``python -m snake_shape_ros.apps.robustness`` (console script ``robustness``); this
alias prints that notice and runs it.  It will be removed in a later release.
"""

import sys

from snake_shape_ros.apps.robustness import main

if __name__ == '__main__':
    print(
        'note: python -m snake_shape_ros.robustness is now python -m snake_shape_ros.apps.robustness',
        file=sys.stderr,
    )
    sys.exit(main())
