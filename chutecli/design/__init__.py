"""``chute design``: hood and spoon synthesised from a brief (docs/design.md).

:mod:`~chutecli.design.layout` places surfaces on a computed stream and lists the
envelope's operating points; :mod:`~chutecli.design.rules` reads each design rule off a
Roberts prediction; :mod:`~chutecli.design.search` runs scipy's optimisers over them;
:mod:`~chutecli.design.outputs` writes the designed case and its tables.
"""
