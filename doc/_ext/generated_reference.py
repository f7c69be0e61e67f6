"""Sphinx extension: put the generated reference tables and the API modules into the pages.

- A page line ``<!-- generated: SECTION -->`` is replaced, when Sphinx reads the page, by that
  section of :mod:`snake_shape_ros.tools.reference`, generated from the code.
- ``<!-- api-modules -->`` becomes one ``automodule`` block per module of
  ``snake_shape_ros/core/``, found in the tree, so that a new core module is documented without
  an edit here.

- ``<!-- optional-toctree: PAGE ... -->`` becomes a toctree of those pages that exist, for pages
  that other work may add.
- In a docstring, a ``|`` outside inline literals is escaped: the core writes absolute values
  as ``|phi_i(t)|``, which reStructuredText would read as a substitution.
- A Python cross-reference that the domain cannot resolve from its module (``JointInput`` in a
  docstring of ``core/selection.py``) resolves to the one documented object whose full name
  ends with it, and to plain code when it names an undocumented object that exists (a module
  constant); an unknown or ambiguous name stays unresolved and fails the build.

A marker naming no section fails the build.
"""

import importlib
import re

from sphinx.util.nodes import make_refnode

from snake_shape_ros.tools import reference

# An inline literal or role span, kept as it is; a grid-table border or a line block is left alone.
LITERAL = re.compile(r'(``.+?``|:[a-z:]+:`[^`]+`|`[^`]+`)')
TABLE_OR_LINE_BLOCK = re.compile(r'^\s*(\+[-=+]+\+\s*$|\| )')
OPTIONAL = re.compile(r'^<!-- optional-toctree: ([\w ]+) -->$', re.M)

API_PACKAGE = 'snake_shape_ros.core'


def api_modules() -> str:
    """MyST blocks documenting every module of the core, the package first, then by name."""
    folder = reference.REPO / 'snake_shape_ros' / 'core'
    blocks = []
    for path in sorted(folder.glob('*.py'), key=lambda p: (p.name != '__init__.py', p.name)):
        module = API_PACKAGE if path.name == '__init__.py' else f'{API_PACKAGE}.{path.stem}'
        options = '   :no-members:\n' if path.name == '__init__.py' else ''
        blocks.append(f'## `{module}`\n\n```{{eval-rst}}\n.. automodule:: {module}\n{options}```\n')
    return '\n'.join(blocks)


def optional_toctree(match, srcdir) -> str:
    """Return a toctree of the pages named in ``match`` that exist under ``srcdir``, or nothing."""
    pages = [name for name in match.group(1).split() if (srcdir / f'{name}.md').is_file()]
    return '```{toctree}\n:maxdepth: 2\n\n' + '\n'.join(pages) + '\n```' if pages else ''


def _expand(app, docname, source):
    text = source[0].replace('<!-- api-modules -->', api_modules())
    text = OPTIONAL.sub(lambda match: optional_toctree(match, app.srcdir), text)
    try:
        source[0] = reference.expand(text)
    except KeyError as exc:
        raise RuntimeError(f'{docname}: no generated section {exc}; see reference.SECTIONS') from exc


def escape_bars(line: str) -> str:
    """Escape every ``|`` of a docstring line outside inline literals and roles."""
    if TABLE_OR_LINE_BLOCK.match(line):
        return line
    parts = LITERAL.split(line)
    return ''.join(part if i % 2 else part.replace('|', '\\|') for i, part in enumerate(parts))


def escape_docstring(lines: list[str]) -> list[str]:
    """:func:`escape_bars` on every line outside literal blocks (after ``::``) and directives."""
    out, block_indent = [], None
    for line in lines:
        indent = len(line) - len(line.lstrip())
        if block_indent is not None and (not line.strip() or indent > block_indent):
            out.append(line)
            continue
        block_indent = indent if line.rstrip().endswith('::') else None
        out.append(escape_bars(line))
    return out


def _escape_docstring(app, what, name, obj, options, lines):
    lines[:] = escape_docstring(lines)


def _exists(module: str | None, cls: str | None, target: str) -> bool:
    """Whether ``target`` names an object of the code (from ``module``, maybe ``cls``), documented or not."""
    for prefix in filter(None, [f'{module}.{cls}' if module and cls else None, module, '']):
        path = f'{prefix}.{target}' if prefix else target
        parts = path.split('.')
        for split in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module('.'.join(parts[:split]))
            except ImportError:
                continue
            try:
                for attr in parts[split:]:
                    obj = getattr(obj, attr)
            except AttributeError:
                break
            return True
    return False


def _resolve_by_suffix(app, env, node, contnode):
    """Resolve an unresolved ``py`` reference to the one documented object ending with its target."""
    if node.get('refdomain') != 'py':
        return None
    target = node['reftarget'].lstrip('.~')
    objects = env.get_domain('py').objects
    found = [name for name in objects if name == target or name.endswith('.' + target)]
    if len(found) != 1:
        return contnode if _exists(node.get('py:module'), node.get('py:class'), target) else None
    entry = objects[found[0]]
    return make_refnode(app.builder, node['refdoc'], entry.docname, entry.node_id, contnode, found[0])


def setup(app):
    """Register the ``source-read`` and ``missing-reference`` hooks."""
    app.connect('source-read', _expand)
    app.connect('autodoc-process-docstring', _escape_docstring)
    app.connect('missing-reference', _resolve_by_suffix)
    return {'parallel_read_safe': True, 'parallel_write_safe': True, 'version': '1'}
