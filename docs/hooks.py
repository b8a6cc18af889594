"""mkdocs hook: the docstrings' Sphinx roles (``:func:`name```) read as plain code in the site.

The package's docstrings use Sphinx roles, which Markdown renders as the role's name followed by
the code span (``:func:<code>evaluate</code>``); this drops the role's name.
"""

import re

ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj):(?=<code>)")


def on_page_content(html, page, config, files):
    return ROLE.sub("", html)
