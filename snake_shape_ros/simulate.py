"""Alias of :mod:`snake_shape_ros.apps.simulate`: ``python -m snake_shape_ros.simulate`` still runs.

The command line moved to ``python -m snake_shape_ros.apps.simulate`` (console script ``simulate``); this
alias prints that notice and runs it.  It will be removed in a later release.
"""

import sys

from snake_shape_ros.apps.simulate import main

if __name__ == '__main__':
    print(
        'note: python -m snake_shape_ros.simulate is now python -m snake_shape_ros.apps.simulate',
        file=sys.stderr,
    )
    sys.exit(main())
