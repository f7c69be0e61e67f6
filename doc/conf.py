"""Sphinx configuration of the snake_shape_ros manual (Markdown pages through MyST).

Build with ``make docs`` (warnings are errors, references are checked): the HTML goes to
``build/docs/html``.  The reference tables are generated from the code at build time
(``_ext/generated_reference.py``), and the API pages come from the core's numpydoc docstrings.
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / '_ext'))
sys.path.insert(0, str(HERE.parent))

project = 'snake_shape_ros'
author = 'snake_shape_ros developers'
copyright = 'snake_shape_ros developers, Apache-2.0'

extensions = [
    'myst_parser',
    'sphinx.ext.autodoc',
    'sphinx.ext.napoleon',
    'sphinx.ext.mathjax',
    'generated_reference',
]
source_suffix = {'.md': 'markdown'}
root_doc = 'index'
exclude_patterns = ['_build', 'results/**', '_ext/**']

myst_enable_extensions = ['dollarmath', 'amsmath', 'colon_fence', 'deflist']
myst_heading_anchors = 3

# numpydoc docstrings through napoleon; the signatures carry the types.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True  # Attributes as fields: a dataclass field is documented once
autodoc_member_order = 'bysource'
autodoc_typehints = 'none'
autodoc_default_options = {'members': True, 'undoc-members': False, 'show-inheritance': False}

nitpicky = True
# Names the docstrings use as plain words for array shapes and types, not as cross-references.
# Napoleon turns every word of a parameter's type into a class reference: "array, shape (M, 2)",
# "int", "1..n".  A lower-case word, a dimension name (one capital, maybe with a suffix), a number
# or a phrase is not a class; the standard library's and numpy's classes have no pages here.
nitpick_ignore_regex = [
    ('py:class', r'[a-z_][a-z0-9_]*'),
    ('py:class', r'[A-Z](_[A-Za-z]+)?'),
    ('py:class', r'[0-9].*'),
    ('py:class', r'.*[ ,()+*/.-].*[^A-Za-z0-9_].*|.* .*'),
    ('py:class', r'(numpy|np|enum|abc|typing|pathlib|dataclasses|collections|concurrent)\..*'),
]

html_theme = 'alabaster'
html_title = 'snake_shape_ros manual'
html_static_path = []
highlight_language = 'none'  # literal blocks of docstrings are formulas, not Python
