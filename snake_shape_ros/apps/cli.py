"""What every command line of the package shares: the parser, number lists and shape arguments.

- :class:`ArgumentParser` takes a value that starts with a minus sign and a digit as a value,
  never as an option, so ``--initial -0.19,-0.82,...`` works as written (plain argparse of
  Python 3.11 here and 3.12 on Ubuntu 24.04 reads ``-0.19,-0.82`` as an unknown option and
  fails with "expected one argument").  Its errors are one line on stderr, exit status 2.
- :func:`float_list` is the argparse type of a comma-separated list of finite numbers.
- :func:`shape_argument` is the argparse type of a shape: a name of ``config/shapes.yaml``
  (:mod:`snake_shape_ros.shapes`) or comma-separated joint angles [rad].

Every command (``simulate``, ``demo``, ``change_shape``, ``benchmark``, the tools) builds its
parser from :class:`ArgumentParser`; ``test/test_cli.py`` checks that.
"""

from __future__ import annotations

import argparse
import math
import re

# A minus sign, then a digit or a point and a digit: a negative number or a list that starts
# with one ('-0.19,-0.82'), never an option name.
NEGATIVE_VALUE = re.compile(r'^-\.?\d')


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` that reads ``-0.19,-0.82`` as a value, with one-line errors."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse asks this pattern whether a '-'-prefixed word is a negative number (a value).
        self._negative_number_matcher = NEGATIVE_VALUE

    def add_argument(self, *args, **kwargs):
        """``argparse`` ``add_argument``; refuses option names that would look like values."""
        for name in args:
            if isinstance(name, str) and NEGATIVE_VALUE.match(name):
                raise ValueError(f'{name}: an option name must not look like a negative number')
        return super().add_argument(*args, **kwargs)

    def error(self, message: str):
        """Print ``prog: error: message`` on one line and exit with status 2."""
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


def parse_floats(text: str, what: str, count: int | None = None) -> list[float]:
    """Parse ``'a,b,c'`` into finite floats.

    Raises
    ------
    ValueError
        With a one-line reason that names ``what``: not a number, not finite, an empty item,
        a wrong count.
    """
    parts = [p.strip() for p in str(text).split(',')]
    if not str(text).strip() or any(p == '' for p in parts):
        raise ValueError(f'{what}: {text!r} is not a comma-separated list of numbers (an empty item)')
    values = []
    for p in parts:
        try:
            value = float(p)
        except ValueError:
            raise ValueError(
                f'{what}: {text!r} is not a comma-separated list of numbers: {p!r} is not a number'
            ) from None
        if not math.isfinite(value):
            raise ValueError(f'{what}: {p!r} is not finite')
        values.append(value)
    if count is not None and len(values) != count:
        raise ValueError(f'{what}: expected {count} values, got {len(values)}')
    return values


def float_list(count: int | None = None):
    """Return an argparse type that parses a comma-separated list of ``count`` finite numbers."""

    def parse(text: str) -> list[float]:
        try:
            return parse_floats(text, 'value', count)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix('value: ')) from None

    parse.__name__ = 'number list'
    return parse


def shape_argument(text: str) -> list[float]:
    """Argparse type of a shape: a name of ``config/shapes.yaml`` or angles ``a1,...,an`` [rad].

    A word without a comma that does not start like a number is a name.  Names are looked up
    in the package's shapes file, which is loaded (and every shape in it checked) on first use.
    The joint count, limits and self-collision of angles are checked later, by the controller.
    """
    text = str(text).strip()
    if shape_name_like(text):
        from snake_shape_ros import params, shapes

        try:
            return list(shapes.get_shape(text).angles)
        except (KeyError, params.ParameterError) as exc:
            raise argparse.ArgumentTypeError(exc.args[0]) from None
    return float_list()(text)


def shape_name_like(text: str) -> bool:
    """Tell a word that can only be a shape name (a letter or '_' first, no comma) from angles."""
    return bool(re.fullmatch(r'[A-Za-z_][A-Za-z0-9_\-]*', text)) and text.lower() not in ('nan', 'inf')


def add_shape_option(parser: argparse.ArgumentParser, flag: str, what: str, **kwargs):
    """Add ``flag`` taking a shape name or comma-separated angles [rad] (see :func:`shape_argument`)."""
    help_text = f'{what}: a name of config/shapes.yaml (change_shape --list) or angles a1,...,an [rad]'
    return parser.add_argument(flag, type=shape_argument, metavar='NAME|ANGLES', help=help_text, **kwargs)
